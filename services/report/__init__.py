"""``hushtune report``: a self-contained HTML page and PNG figures of a study, campaign or controllers.

``data`` gathers (read layer + simulator), ``figures`` draws PNG bytes from plain data, ``html``
builds the page, ``build`` turns gathered data into the page's sections. :func:`write` puts the
page (``report.html``, figures embedded as data URIs) and every figure (``NAME.png``) in a folder.
"""

from __future__ import annotations

from pathlib import Path

from services.report.build import Built
from services.report.html import page

PAGE = "report.html"


def write(built: Built, out: Path) -> list[Path]:
    """Write ``report.html`` and one PNG per figure into ``out`` (created); returns the paths."""
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for f in built.figures:
        path = out / f"{f.name}.png"
        path.write_bytes(f.png)
        paths.append(path)
    html = out / PAGE
    html.write_text(page(built.title, built.subtitle, built.sections), encoding="utf-8")
    return [html, *paths]
