"""The report page: one self-contained HTML file from sections of tables and figures.

Pure (strings in, a string out). Figures are embedded as ``data:image/png;base64`` URIs, so the
HTML file alone can be mailed or archived and still shows every figure; each figure also links to
its PNG file written beside the page (``<a href="NAME.png">``) for use elsewhere. No script, no
external stylesheet, no network.
"""

from __future__ import annotations

import base64
from collections.abc import Sequence
from dataclasses import dataclass, field
from html import escape


@dataclass(frozen=True)
class Table:
    """A table: a caption, column headers and rows of already formatted cells."""

    caption: str
    header: Sequence[str]
    rows: Sequence[Sequence[str]]
    note: str = ""


@dataclass(frozen=True)
class FigureRef:
    """A figure: its file name (``NAME.png``), caption and PNG bytes."""

    name: str
    caption: str
    png: bytes


@dataclass(frozen=True)
class Section:
    """A titled part of the page: paragraphs, tables, then figures."""

    title: str
    paragraphs: Sequence[str] = ()
    tables: Sequence[Table] = ()
    figures: Sequence[FigureRef] = field(default_factory=list)


STYLE = """
body{font-family:system-ui,-apple-system,"Segoe UI",sans-serif;margin:0 auto;max-width:1180px;
padding:16px 20px;color:#222;line-height:1.4}
h1{font-size:1.5em;margin:.2em 0}
h2{font-size:1.2em;border-bottom:1px solid #ddd;padding-bottom:.2em;margin-top:1.6em}
table{border-collapse:collapse;margin:.6em 0 1em;font-size:.9em}
caption{text-align:left;font-weight:600;padding:.3em 0}
th,td{border:1px solid #ddd;padding:3px 8px}th{background:#f4f4f4;text-align:left}
td.n{text-align:right;font-variant-numeric:tabular-nums}
figure{margin:1em 0}figure img{max-width:100%;height:auto;border:1px solid #eee}
figcaption{font-size:.9em;color:#555}.note{font-size:.85em;color:#666}.wrap{overflow-x:auto}
"""


def _cell(text: str) -> str:
    numeric = text[:1].isdigit() or (text[:1] in "+-" and text[1:2].isdigit())
    return f'<td class="n">{escape(text)}</td>' if numeric else f"<td>{escape(text)}</td>"


def table_html(t: Table) -> str:
    """One ``<table>`` (wrapped so a wide one scrolls instead of overflowing a narrow screen)."""
    head = "".join(f"<th>{escape(h)}</th>" for h in t.header)
    body = "".join("<tr>" + "".join(_cell(c) for c in row) + "</tr>" for row in t.rows)
    note = f'<p class="note">{escape(t.note)}</p>' if t.note else ""
    return (
        f'<div class="wrap"><table><caption>{escape(t.caption)}</caption><thead><tr>{head}</tr></thead>'
        f"<tbody>{body}</tbody></table></div>{note}"
    )


def figure_html(f: FigureRef) -> str:
    """One ``<figure>``: the PNG embedded, linking to its file beside the page."""
    data = base64.b64encode(f.png).decode("ascii")
    return (
        f'<figure id="fig-{escape(f.name)}"><a href="{escape(f.name)}.png">'
        f'<img src="data:image/png;base64,{data}" alt="{escape(f.caption)}"></a>'
        f"<figcaption>{escape(f.caption)} ({escape(f.name)}.png)</figcaption></figure>"
    )


def page(title: str, subtitle: str, sections: Sequence[Section]) -> str:
    """The whole HTML document."""
    parts = [f"<h1>{escape(title)}</h1>", f'<p class="note">{escape(subtitle)}</p>']
    for s in sections:
        parts.append(f"<h2>{escape(s.title)}</h2>")
        parts.extend(f"<p>{escape(p)}</p>" for p in s.paragraphs)
        parts.extend(table_html(t) for t in s.tables)
        parts.extend(figure_html(f) for f in s.figures)
    body = "\n".join(parts)
    return (
        f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f'<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>{escape(title)}</title><style>{STYLE}</style></head><body>\n{body}\n</body></html>\n"
    )
