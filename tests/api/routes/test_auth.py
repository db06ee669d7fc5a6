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
