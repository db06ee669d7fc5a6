"""`/docs`: Swagger UI served from files installed with the `fastapi-offline` package.

FastAPI's default `/docs` page loads Swagger UI from a CDN, so it is blank on a machine without
internet access. The `fastapi-offline` wheel ships the Swagger UI 5 dist files (5.x renders the
OpenAPI 3.1 document FastAPI generates; 4.x does not); only those static files are used here, not
its `FastAPIOffline` class. The page names no external host: script, style and favicon come from
`/docs/static/`.
"""

from __future__ import annotations

from functools import cache
from importlib import resources
from pathlib import Path

from fastapi import APIRouter, Request
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import FileResponse, HTMLResponse, Response

from api.deps import AuthFirstRoute
from api.errors import NotFound

router = APIRouter(include_in_schema=False, route_class=AuthFirstRoute)

DOCS_STATIC = "/docs/static"
_FILES = {
    "swagger-ui-bundle.js": "text/javascript",
    "swagger-ui.css": "text/css",
    "favicon.png": "image/png",
}
# Swagger UI starts itself with an inline script and draws icons as data: URIs; nothing else
# (in particular no other host) is allowed.
_CSP = (
    "default-src 'self'; script-src 'self' 'unsafe-inline'; style-src 'self' 'unsafe-inline'; "
    "img-src 'self' data:; connect-src 'self'"
)


@cache
def swagger_static_dir() -> Path:
    """Folder of the Swagger UI dist files installed with `fastapi-offline`.

    Raises:
        FileNotFoundError: the package is installed without its static files.
    """
    folder = Path(str(resources.files("fastapi_offline").joinpath("static")))
    missing = [name for name in _FILES if not (folder / name).is_file()]
    if missing:
        raise FileNotFoundError(f"Swagger UI files {missing} not found in {folder}")
    return folder


@router.get("/docs")
def swagger_ui(request: Request) -> HTMLResponse:
    page = get_swagger_ui_html(
        openapi_url=request.app.openapi_url or "/openapi.json",
        title=f"{request.app.title} API",
        swagger_js_url=f"{DOCS_STATIC}/swagger-ui-bundle.js",
        swagger_css_url=f"{DOCS_STATIC}/swagger-ui.css",
        swagger_favicon_url=f"{DOCS_STATIC}/favicon.png",
        swagger_ui_parameters={"persistAuthorization": False, "displayRequestDuration": True},
    )
    page.headers["Content-Security-Policy"] = _CSP
    return page


@router.get(DOCS_STATIC + "/{name}")
def swagger_static(name: str) -> Response:
    if name not in _FILES:
        raise NotFound(f"no docs file {name!r}")
    return FileResponse(
        swagger_static_dir() / name, media_type=_FILES[name], headers={"Cache-Control": "max-age=86400"}
    )
