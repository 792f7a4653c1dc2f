"""Static reports: ``report.md`` (figures linked) and ``report.html`` (one self-contained file, figures
embedded, no scripts, no network), so a result opens offline in any browser and reads on GitHub.
"""

from __future__ import annotations

import base64
import dataclasses
import datetime as _dt
import html
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from opencsi._version import code_version
from opencsi.core.atomic import atomic_write_text

#: characters that Markdown reads as markup in a table cell or a heading
_MD_SPECIAL = str.maketrans({c: "\\" + c for c in "\\`*_[]<>|#"})


def md_escape(text: object) -> str:
    """``text`` as literal Markdown: what a user names (a method, a map, a split) cannot open a link,
    an HTML tag or a new table column."""
    return str(text).translate(_MD_SPECIAL)


@dataclasses.dataclass
class Table:
    """A table: ``columns`` names and ``rows`` of cells (numbers are formatted with ``number_format``)."""

    columns: Sequence[str]
    rows: Sequence[Sequence[Any]]
    caption: str = ""
    number_format: str = "{:.1f}"

    def cell(self, value: Any) -> str:
        if isinstance(value, float):
            return self.number_format.format(value)
        return str(value)


@dataclasses.dataclass
class Figure:
    """A PNG (or SVG) file and what it shows."""

    path: Path
    caption: str = ""


@dataclasses.dataclass
class Section:
    title: str
    text: str = ""
    #: preformatted text (logs, summaries), shown verbatim
    code: str = ""
    tables: list[Table] = dataclasses.field(default_factory=list)
    figures: list[Figure] = dataclasses.field(default_factory=list)


_CSS = """
body{font:15px/1.5 -apple-system,'DejaVu Sans',Helvetica,Arial,sans-serif;max-width:1100px;margin:2em auto;
padding:0 1em;color:#1d2330}
h1{font-size:1.8em;border-bottom:2px solid #2a6fb0;padding-bottom:.2em}h2{margin-top:1.8em;color:#2a6fb0}
table{border-collapse:collapse;margin:1em 0}th,td{border:1px solid #c9d3de;padding:.3em .7em;text-align:right}
th{background:#eef3f8}td:first-child,th:first-child{text-align:left}caption{caption-side:bottom;color:#5a6472;
font-size:.9em;padding-top:.3em}figure{margin:1em 0;display:inline-block;max-width:100%}
img{max-width:100%;border:1px solid #e3e8ee}figcaption{color:#5a6472;font-size:.9em}
pre{background:#f5f7fa;padding:.8em;overflow-x:auto;font-size:.85em}.meta{color:#5a6472;font-size:.9em}
"""


def _md_table(t: Table) -> str:
    head = "| " + " | ".join(t.columns) + " |"
    sep = "|" + "|".join("---" for _ in t.columns) + "|"
    body = ["| " + " | ".join(t.cell(c) for c in row) + " |" for row in t.rows]
    out = "\n".join([head, sep, *body])
    return out + (f"\n\n*{t.caption}*" if t.caption else "")


def _html_table(t: Table) -> str:
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in t.columns)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(t.cell(c))}</td>" for c in row) + "</tr>" for row in t.rows
    )
    cap = f"<caption>{html.escape(t.caption)}</caption>" if t.caption else ""
    return f"<table>{cap}<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _data_uri(path: Path) -> str:
    mime = {".png": "image/png", ".svg": "image/svg+xml", ".jpg": "image/jpeg"}.get(path.suffix.lower())
    if mime is None:
        raise ValueError(f"{path}: a report figure must be PNG, SVG or JPEG")
    return f"data:{mime};base64," + base64.b64encode(path.read_bytes()).decode("ascii")


def _paragraphs_html(text: str) -> str:
    return "".join(f"<p>{html.escape(p.strip())}</p>" for p in text.split("\n\n") if p.strip())


def write_report(
    out_dir: Path | str,
    title: str,
    sections: Sequence[Section],
    provenance: dict[str, Any] | None = None,
) -> tuple[Path, Path]:
    """Write ``out_dir/report.md`` and ``out_dir/report.html``; return their paths.

    Figures must already be files; the Markdown links them relative to ``out_dir``, the HTML embeds them.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stamp = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    meta = f"Generated {stamp} by opencsi {code_version()}."
    md = [f"# {title}", "", meta, ""]
    body = [f"<h1>{html.escape(title)}</h1>", f'<p class="meta">{html.escape(meta)}</p>']
    for s in sections:
        md += [f"## {s.title}", ""]
        body.append(f"<h2>{html.escape(s.title)}</h2>")
        if s.text:
            md += [s.text.strip(), ""]
            body.append(_paragraphs_html(s.text))
        if s.code:
            md += ["```", s.code.rstrip(), "```", ""]
            body.append(f"<pre>{html.escape(s.code.rstrip())}</pre>")
        for t in s.tables:
            md += [_md_table(t), ""]
            body.append(_html_table(t))
        for f in s.figures:
            fp = Path(f.path)
            try:
                rel = fp.resolve().relative_to(out.resolve())
            except ValueError:
                rel = fp
            md += [f"![{f.caption}]({rel.as_posix()})", ""]
            if f.caption:
                md += [f"*{f.caption}*", ""]
            alt = html.escape(f.caption or fp.name)
            body.append(
                f'<figure><img src="{_data_uri(fp)}" alt="{alt}"><figcaption>{alt}</figcaption></figure>'
            )
    if provenance:
        prov = json.dumps(provenance, indent=2, default=str)
        md += ["## Provenance", "", "```json", prov, "```", ""]
        body += ["<h2>Provenance</h2>", f"<pre>{html.escape(prov)}</pre>"]
    md_path, html_path = out / "report.md", out / "report.html"
    atomic_write_text(md_path, "\n".join(md))
    page = (
        '<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">'
        f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>"
        + "\n".join(body)
        + "</body></html>\n"
    )
    atomic_write_text(html_path, page)
    return md_path, html_path
