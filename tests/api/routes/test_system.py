"""`/health`, `/metrics`, the dashboard files and the OpenAPI document."""

from __future__ import annotations

import re

from fastapi.testclient import TestClient

from api.routes.dashboard import plotly_js_path
from tests.api.conftest import MINIMAL_SPEC, Keys
from tests.api.helpers import add_trials, set_status


def test_health_reports_database(client: TestClient) -> None:
    r = client.get("/health")
    assert r.status_code == 200
    assert r.json() == {"status": "ok", "database": "ok", "broker": "not_used", "executor": "local"}


def test_metrics_counts_studies_and_trials(client: TestClient, keys: Keys) -> None:
    store = client.app.state.store
    ids = [
        client.post("/api/v1/studies", json=MINIMAL_SPEC, headers=keys.owner).json()["id"] for _ in range(3)
    ]
    add_trials(store, ids[0], [3.0, 2.0, None], statuses=["complete", "failed", "pending"], status="running")
    set_status(store, ids[1], "completed")
    r = client.get("/metrics", headers=keys.reader)
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/plain; version=0.0.4")
    values = dict(re.findall(r"^(\S+) (\S+)$", r.text, flags=re.M))
    assert values['hushtune_studies{status="running"}'] == "1"
    assert values['hushtune_studies{status="completed"}'] == "1"
    assert values['hushtune_studies{status="queued"}'] == "1"
    assert values["hushtune_trials_completed_total"] == "1"
    assert values["hushtune_trials_failed_total"] == "1"
    assert values["hushtune_queue_depth"] == "1"
    assert float(values["hushtune_evaluations_per_second"]) == 2 / 1.5


def test_dashboard_serves_page_script_and_packaged_plotly(client: TestClient) -> None:
    page = client.get("/dashboard")
    assert page.status_code == 200 and "/dashboard/static/main.js" in page.text
    # plotly.js is loaded on first use by the page's core module, from the server, never a CDN.
    assert '"/dashboard/static/plotly.min.js"' in client.get("/dashboard/static/core.js").text
    assert client.get("/").url.path == "/dashboard"
    js = client.get("/dashboard/static/plotly.min.js")
    assert js.status_code == 200 and js.content == plotly_js_path().read_bytes()
    assert client.get("/dashboard/static/main.js").status_code == 200
    assert client.get("/dashboard/static/../settings.py").status_code == 404
    assert client.get("/dashboard/static/secret.py").status_code == 404


def test_openapi_has_stable_ids_and_error_schema(client: TestClient) -> None:
    spec = client.get("/openapi.json").json()
    ops = {op["operationId"] for path in spec["paths"].values() for op in path.values()}
    assert {"create_study", "list_studies", "get_study", "get_convergence", "list_trials", "get_trial"} <= ops
    post = spec["paths"]["/api/v1/studies"]["post"]
    assert post["responses"]["422"]["content"]["application/json"]["schema"]["$ref"].endswith("/ErrorBody")
    assert "HTTPValidationError" not in spec["components"]["schemas"]


def _referenced_urls(html: str) -> list[str]:
    # Every URL the page loads or links: src/href attributes and url: "..." in the inline init script.
    return re.findall(r"""(?:src|href)\s*=\s*["']([^"']+)["']|\burl\s*:\s*["']([^"']+)["']""", html)


def test_docs_page_loads_only_local_files(client: TestClient) -> None:
    page = client.get("/docs")
    assert page.status_code == 200 and "SwaggerUIBundle" in page.text
    urls = [a or b for a, b in _referenced_urls(page.text)]
    assert "/docs/static/swagger-ui-bundle.js" in urls and "/docs/static/swagger-ui.css" in urls
    assert "/openapi.json" in urls
    external = [u for u in urls if re.match(r"^(?:[a-z][a-z0-9+.-]*:)?//", u, flags=re.I)]
    assert external == [], external
    assert not re.search(r"(?:https?:)?//[a-z0-9.-]+\.[a-z]{2,}", page.text, flags=re.I)
    csp = page.headers["content-security-policy"]
    assert "default-src 'self'" in csp and "http" not in csp
    for url in urls:
        if url.startswith("/docs/static/"):
            r = client.get(url)
            assert r.status_code == 200 and len(r.content) > 1000, url
    # Swagger UI 5 (not 4) is needed to render the OpenAPI 3.1 document FastAPI writes.
    bundle = client.get("/docs/static/swagger-ui-bundle.js").text
    assert client.get("/openapi.json").json()["openapi"].startswith("3.1")
    assert "oas31" in bundle.lower() or "OpenAPI 3.1" in bundle
    assert client.get("/docs/static/../app.py").status_code == 404
    assert client.get("/docs/static/index.html").status_code == 404


READ_ROUTES = [
    "/api/v1/studies",
    "/api/v1/studies/1",
    "/api/v1/studies/1/trials",
    "/api/v1/studies/1/convergence",
    "/api/v1/studies/1/best",
    "/api/v1/studies/1/events",
    "/api/v1/trials/1",
    "/api/v1/campaigns",
    "/api/v1/campaigns/1",
    "/api/v1/campaigns/1/summary",
    "/api/v1/controllers",
    "/api/v1/controllers/1",
    "/api/v1/controllers/1/evaluations",
    "/api/v1/evaluations/1",
    "/api/v1/evaluations/1/trace",
    "/api/v1/evaluations/1/noise-map",
    "/api/v1/missions",
    "/api/v1/missions/1",
    "/metrics",
]


def test_every_read_route_needs_the_read_scope(client: TestClient, keys: Keys) -> None:
    for path in READ_ROUTES:
        assert client.get(path).status_code == 401, path
        assert client.get(path, headers=keys.writer_only).status_code == 403, path


def test_unknown_ids_are_404_on_every_read_route(client: TestClient, keys: Keys) -> None:
    for path in READ_ROUTES:
        if path.count("/") >= 4 and path.split("/")[4] == "1":
            missing = path.replace("/1", "/987654", 1)
            r = client.get(missing, headers=keys.reader)
            assert r.status_code == 404, missing
            assert r.json()["error"]["code"] == "not_found"


def test_cors_off_by_default_and_on_when_configured(settings, store, client: TestClient) -> None:
    from api.app import create_app

    pre = {"Origin": "http://dash.example", "Access-Control-Request-Method": "GET"}
    assert "access-control-allow-origin" not in client.options("/api/v1/studies", headers=pre).headers
    app = create_app(
        settings.model_copy(update={"api_cors_origins": ["http://dash.example"]}),
        store,
    )
    with TestClient(app) as c:
        r = c.options("/api/v1/studies", headers=pre)
        assert r.headers["access-control-allow-origin"] == "http://dash.example"


def test_default_bind_is_loopback() -> None:
    from api.settings import ApiSettings

    assert ApiSettings().host == "127.0.0.1"
