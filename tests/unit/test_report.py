"""Reports: Markdown with linked figures, a self-contained HTML page that opens in a browser offline."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.image
import matplotlib.pyplot as plt
import numpy as np
import pytest

from opencsi.plots.pages import Figure, Section, Table, write_report
from tests import browser


@pytest.fixture
def report(tmp_path):
    fig, ax = plt.subplots(figsize=(4, 3))
    ax.plot(np.arange(10), np.arange(10) ** 2, color="tab:red", lw=4)
    png = tmp_path / "curve.png"
    fig.savefig(png, dpi=80)
    plt.close(fig)
    sections = [
        Section(
            "Errors",
            "Median error per method.\n\nSecond paragraph <with> markup.",
            tables=[Table(["method", "median cm"], [["paper CNN", 12.345], ["kNN", 8.0]], "test set")],
            figures=[Figure(png, "a red curve")],
        ),
    ]
    return write_report(tmp_path, "Test report", sections, provenance={"seed": 3})


def test_markdown_links_figures_relatively_and_holds_the_table(report):
    md, _ = report
    text = md.read_text()
    assert "![a red curve](curve.png)" in text
    assert "| paper CNN | 12.3 |" in text and '"seed": 3' in text


def test_html_is_self_contained_and_escapes_text(report):
    _, page = report
    text = page.read_text()
    assert "data:image/png;base64," in text and 'curve.png"' not in text
    assert "&lt;with&gt;" in text and "<script" not in text
    assert 'src="http' not in text and 'href="http' not in text  # nothing to fetch: opens offline


@pytest.mark.skipif(browser.CHROMIUM is None, reason="chromium is not installed (make test installs it)")
def test_the_html_report_opens_in_headless_chromium_without_errors(report, tmp_path):
    _, page = report
    shot = tmp_path / "shot.png"
    dom, log = browser.render(page, shot, width=900, height=900)
    assert "paper CNN" in dom and "<table>" in dom
    assert browser.console_errors(log) == []
    img = matplotlib.image.imread(shot)
    assert img.shape[0] == 900 and img.shape[1] == 900
    # the embedded figure was decoded and painted: a red curve is on the screenshot
    red = (img[..., 0] > 0.7) & (img[..., 1] < 0.4) & (img[..., 2] < 0.4)
    assert red.sum() > 200
