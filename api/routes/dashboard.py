"""The dashboard: a static page and script, plus plotly.js served from the installed `plotly` package.

Serving plotly.js from the package's own files (`plotly/package_data/plotly.min.js`) keeps the
dashboard working offline and pins the chart library to the installed version. The page holds no
secret: the user pastes an API key, which stays in the browser's session storage and is sent as
`Authorization: Bearer` by `fetch` (event streams are read with `fetch` too, since `EventSource`
cannot send headers).
"""

from __future__ import annotations

import re
from functools import cache
from importlib import resources
from pathlib import Path

from fastapi import APIRouter
from fastapi.responses import FileResponse, HTMLResponse, RedirectResponse, Response

from api.deps import AuthFirstRoute
from api.errors import NotFound

router = APIRouter(include_in_schema=False, route_class=AuthFirstRoute)

_STATIC = Path(__file__).resolve().parent.parent / "dashboard"
# The page's own files: its ES modules and style sheet, by plain names only (no path can escape _STATIC).
_NAME = re.compile(r"[a-z][a-z0-9_-]*\.(js|css)")
_MEDIA = {".js": "text/javascript", ".css": "text/css"}
_SECURITY_HEADERS = {
    "Content-Security-Policy": "default-src 'self'; style-src 'self' 'unsafe-inline'; img-src 'self' data:; "
    "script-src 'self' 'unsafe-eval'",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
}


@cache
def plotly_js_path() -> Path:
    """Path of the plotly.js bundle shipped inside the `plotly` Python package."""
    path = Path(str(resources.files("plotly").joinpath("package_data/plotly.min.js")))
    if not path.is_file():
        raise FileNotFoundError(f"plotly.min.js not found in the plotly package ({path})")
    return path


@router.get("/")
def root() -> RedirectResponse:
    return RedirectResponse("/dashboard")


@router.get("/dashboard")
def dashboard_page() -> HTMLResponse:
    html = (_STATIC / "index.html").read_text(encoding="utf-8")
    return HTMLResponse(html, headers=_SECURITY_HEADERS)


@router.get("/dashboard/static/{name}")
def dashboard_static(name: str) -> Response:
    if name == "plotly.min.js":
        return FileResponse(
            plotly_js_path(), media_type="text/javascript", headers={"Cache-Control": "max-age=86400"}
        )
    media = _MEDIA.get(Path(name).suffix)
    if media is None or not _NAME.fullmatch(name) or not (_STATIC / name).is_file():
        raise NotFound(f"no dashboard file {name!r}")
    return FileResponse(_STATIC / name, media_type=media, headers={"Cache-Control": "no-cache"})
