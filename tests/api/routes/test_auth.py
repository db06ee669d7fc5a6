"""Authentication and authorization: 401 without a valid key, 403 without scope or ownership."""

from __future__ import annotations

import logging

import pytest
from fastapi.testclient import TestClient

from api.app import create_app
from services.keys import revoke_key
from tests.api.conftest import MINIMAL_SPEC, Keys


def _study(client: TestClient, headers: dict[str, str]) -> int:
    r = client.post("/api/v1/studies", json=MINIMAL_SPEC, headers=headers)
    assert r.status_code == 201, r.text
    return r.json()["id"]


@pytest.mark.parametrize(
    ("method", "path"),
    [
        ("GET", "/api/v1/studies"),
        ("POST", "/api/v1/studies"),
        ("GET", "/api/v1/studies/1"),
        ("GET", "/metrics"),
    ],
)
def test_no_key_is_401_with_bearer_challenge(client: TestClient, keys: Keys, method: str, path: str) -> None:
    r = client.request(method, path, json=MINIMAL_SPEC if method == "POST" else None)
    assert r.status_code == 401
    assert r.headers["www-authenticate"] == "Bearer"
    assert r.json()["error"]["code"] == "unauthorized"


@pytest.mark.parametrize("value", ["Bearer nope", "Bearer ht_0123456789_" + "a" * 43, "Basic abc", "Bearer "])
def test_unknown_or_malformed_key_is_401(client: TestClient, keys: Keys, value: str) -> None:
    assert client.get("/api/v1/studies", headers={"Authorization": value}).status_code == 401


def test_wrong_scope_is_403(client: TestClient, keys: Keys) -> None:
    r = client.post("/api/v1/studies", json=MINIMAL_SPEC, headers=keys.reader)
    assert r.status_code == 403 and "write" in r.json()["error"]["message"]
    assert client.get("/api/v1/studies", headers=keys.writer_only).status_code == 403
    assert client.get("/api/v1/studies", headers=keys.reader).status_code == 200


def test_other_owner_is_403_and_admin_may_act(client: TestClient, keys: Keys) -> None:
    sid = _study(client, keys.owner)
    for action in ("pause", "resume", "cancel"):
        assert client.post(f"/api/v1/studies/{sid}/{action}", headers=keys.other).status_code == 403
    assert client.delete(f"/api/v1/studies/{sid}", headers=keys.other).status_code == 403
    # Reading is open to any key with `read`.
    assert client.get(f"/api/v1/studies/{sid}", headers=keys.other).status_code == 200
    assert client.post(f"/api/v1/studies/{sid}/pause", headers=keys.admin).json()["status"] == "paused"


def test_revoked_key_is_401(client: TestClient, keys: Keys, store) -> None:
    assert client.get("/api/v1/studies", headers=keys.owner).status_code == 200
    revoke_key(store, "owner")
    assert client.get("/api/v1/studies", headers=keys.owner).status_code == 401


def test_public_read_allows_anonymous_get_only(settings, store, keys: Keys) -> None:
    app = create_app(settings.model_copy(update={"api_public_read": True}), store)
    with TestClient(app) as c:
        assert c.get("/api/v1/studies").status_code == 200
        assert c.post("/api/v1/studies", json=MINIMAL_SPEC).status_code == 401
        # A bad key is still refused: public read is for anonymous callers, not wrong keys.
        assert c.get("/api/v1/studies", headers={"Authorization": "Bearer nope"}).status_code == 401


def test_key_never_logged(client: TestClient, keys: Keys, caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.DEBUG)
    client.get("/api/v1/studies", headers=keys.owner)
    client.get("/api/v1/studies/999", headers=keys.owner)
    client.post("/api/v1/studies", json={"bad": 1}, headers=keys.owner)
    text = "\n".join(r.getMessage() for r in caplog.records)
    assert keys.raw["owner"] not in text
    assert keys.raw["owner"][14:] not in text


def test_stored_keys_are_hashes(store, keys: Keys) -> None:
    from sqlalchemy import select

    from services.store.models import ApiKey

    with store.transaction() as s:
        stored = [tuple(r) for r in s.execute(select(ApiKey.prefix, ApiKey.key_hash))]
    for raw in keys.raw.values():
        assert all(raw != h and raw[14:] not in h for _, h in stored)


def _write_operations(app) -> list[tuple[str, str]]:
    """Every POST and DELETE of the API (from its OpenAPI document), path ids filled with 1."""
    import re

    out = []
    for path, item in app.openapi()["paths"].items():
        for method in item:
            if method in ("post", "delete") and path.startswith("/api/v1"):
                out.append((method.upper(), re.sub(r"\{[^}]+\}", "1", path)))
    return sorted(out)


def test_the_key_is_checked_before_the_body_is_parsed(client: TestClient, keys: Keys) -> None:
    """FastAPI parses a JSON body before any dependency; our routes check the key first."""
    operations = _write_operations(client.app)
    assert ("POST", "/api/v1/studies") in operations and len(operations) >= 10
    body = b'{"name": "x", '
    json_type = {"Content-Type": "application/json"}
    for method, path in operations:
        r = client.request(method, path, content=body, headers=json_type)
        assert r.status_code == 401, (method, path, r.text)
        assert r.headers["www-authenticate"] == "Bearer" and r.json()["error"]["code"] == "unauthorized"
        bad_key = {**json_type, "Authorization": "Bearer ht_0123456789_" + "a" * 43}
        assert client.request(method, path, content=body, headers=bad_key).status_code == 401
        r = client.request(method, path, content=body, headers={**json_type, **keys.reader})
        assert r.status_code == 403, (method, path, r.text)
    # With a key that may write, the same body is what is wrong.
    r = client.post("/api/v1/studies", headers={**json_type, **keys.owner}, content=body)
    assert r.status_code == 422 and r.json()["error"]["fields"][0]["type"] == "json_invalid"
    # A body that is JSON but not a study is also refused as unauthenticated first.
    assert client.post("/api/v1/studies", json={"budget": "lots"}).status_code == 401
    assert client.post("/api/v1/campaigns", json=[1, 2]).status_code == 401


def test_public_read_does_not_open_writes_with_a_malformed_body(settings, store, keys: Keys) -> None:
    app = create_app(settings.model_copy(update={"api_public_read": True}), store)
    with TestClient(app) as c:
        bad = {"content": b"{", "headers": {"Content-Type": "application/json"}}
        assert c.post("/api/v1/studies", **bad).status_code == 401
        assert c.post("/api/v1/missions", **bad).status_code == 401
        assert c.get("/api/v1/studies?limit=0").status_code == 422  # anonymous reads are validated as before
        assert c.get("/api/v1/studies").status_code == 200


def test_every_router_checks_the_key_first() -> None:
    """A new router built without `AuthFirstRoute` would answer 422 before 401 again."""
    from api.deps import AuthFirstRoute, needed_scope
    from api.routes import campaigns, controllers, evaluations, missions, studies, system, trials

    checked = 0
    for module in (studies, trials, campaigns, controllers, evaluations, missions, system):
        for route in module.router.routes:
            assert isinstance(route, AuthFirstRoute), (module.__name__, route)
            checked += needed_scope(route.dependant) is not None
    assert checked >= 25
