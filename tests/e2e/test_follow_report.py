"""The workbench's report opens in headless Chromium with no console errors and its figures decoded."""

import matplotlib.image
import pytest

from opencsi.commands.cli import main
from tests import browser


@pytest.mark.slow
@pytest.mark.skipif(browser.CHROMIUM is None, reason="chromium is not installed (make test installs it)")
def test_the_follow_report_opens_in_headless_chromium_without_errors(tmp_path):
    out = tmp_path / "follow"
    rc = main(
        [
            "follow",
            "--suite",
            "--floor",
            "s-bend",
            "--floor",
            "x-crossing",
            "--follower",
            "pid",
            "--follower",
            "original",
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    assert rc == 0
    dom, log = browser.render(out / "report.html", out / "screenshot.png", width=1200, height=3000)
    assert browser.console_errors(log) == []
    assert "Followers side by side" in dom and "original" in dom and "x-crossing" in dom
    assert dom.count("<img") == 3
    for name in ("trajectories", "cross_track", "sensors"):
        assert matplotlib.image.imread(out / "figures" / f"{name}.png").shape[0] > 200
    assert matplotlib.image.imread(out / "screenshot.png").shape[:2] == (3000, 1200)
