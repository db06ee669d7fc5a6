"""Notes on studies and controllers: `PATCH /studies/{id}` and `PATCH /controllers/{id}`, on both databases.

The rules are the descriptions' (``hushtune.limits``, ``services.studies.spec.Description``): up to
2000 characters, tab/LF/CR but no other control character, no NUL (PostgreSQL refuses it), no lone
surrogate; only the owner (or an admin) with the write scope may write, as for pause and cancel.
The note is stored: it reads back through the API and the CLI after a fresh connection.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from api.app import create_app
from api.settings import ApiSettings
from services.catalog import seed
from services.keys import create_key
from services.store.db import Store
from services.store.testing import backend_store
from tests.api.conftest import MINIMAL_SPEC

API = "/api/v1"
NOTE = "tuned for the unseen mission;\tsee run 3\r\nsecond line: Ünïcode ✓"


@pytest.fixture(params=["sqlite", pytest.param("postgresql", marks=pytest.mark.integration)])
def env(
    request: pytest.FixtureRequest, tmp_path: Path
) -> Iterator[tuple[TestClient, dict[str, dict[str, str]], Store]]:
    with backend_store(request.param, tmp_path) as store:
        seed(store)
        heads = {}
        for name, scopes in (
            ("owner", "read,write"),
            ("other", "read,write"),
            ("reader", "read"),
            ("admin", "admin"),
        ):
            raw, _ = create_key(store, name, scopes)
            heads[name] = {"Authorization": f"Bearer {raw}"}
        app = create_app(ApiSettings(database_url=store.url), store)
        with TestClient(app) as client:
            yield client, heads, store


def _study(client: TestClient, h: dict[str, str]) -> int:
    r = client.post(f"{API}/studies", json=MINIMAL_SPEC, headers=h)
    assert r.status_code == 201, r.text
    assert r.json()["note"] == ""
    return int(r.json()["id"])


def _controller(client: TestClient, h: dict[str, str]) -> int:
    gains = client.get(f"{API}/controllers?source=manual", headers=h).json()["data"][0]["gains"]
    r = client.post(f"{API}/controllers", json={"name": "mine", "gains": gains}, headers=h)
    assert r.status_code == 201, r.text
    assert r.json()["note"] == ""
    return int(r.json()["id"])


@pytest.mark.parametrize("kind", ["studies", "controllers"])
def test_the_owner_writes_a_note_that_reads_back(env, kind: str) -> None:  # type: ignore[no-untyped-def]
    client, h, store = env
    ident = _study(client, h["owner"]) if kind == "studies" else _controller(client, h["owner"])
    url = f"{API}/{kind}/{ident}"
    r = client.patch(url, json={"note": NOTE}, headers=h["owner"])
    assert r.status_code == 200, r.text
    assert r.json()["note"] == NOTE and r.json()["id"] == ident
    assert client.get(url, headers=h["reader"]).json()["note"] == NOTE
    # The longest note, by an admin; then cleared.
    longest = "x" * 2000
    assert client.patch(url, json={"note": longest}, headers=h["admin"]).json()["note"] == longest
    assert client.patch(url, json={"note": ""}, headers=h["owner"]).json()["note"] == ""
    # What the listing says is the stored row (a fresh session).
    with store.transaction() as s:
        from services.store import queries

        row = queries.get_study(s, ident) if kind == "studies" else queries.get_controller(s, ident)
        assert row is not None and row.note == ""


@pytest.mark.parametrize("kind", ["studies", "controllers"])
@pytest.mark.parametrize(
    ("body", "reason"),
    [
        ({"note": "x" * 2001}, "at most 2000 characters"),
        ({"note": "bell\x07"}, "U+0007"),
        ({"note": "nul\x00"}, "NUL"),
        ({"note": 5}, "string"),
        ({}, "required"),
    ],
)
def test_a_bad_note_is_422_naming_the_field_and_nothing_changes(
    env, kind: str, body: dict, reason: str
) -> None:  # type: ignore[no-untyped-def]
    client, h, _ = env
    ident = _study(client, h["owner"]) if kind == "studies" else _controller(client, h["owner"])
    url = f"{API}/{kind}/{ident}"
    assert client.patch(url, json={"note": "kept"}, headers=h["owner"]).status_code == 200
    r = client.patch(url, json=body, headers=h["owner"])
    assert r.status_code == 422, r.text
    err = r.json()["error"]
    assert [f["field"] for f in err["fields"]] == ["note"], err
    assert reason.lower() in err["fields"][0]["reason"].lower(), err
    assert client.get(url, headers=h["reader"]).json()["note"] == "kept"


def test_a_lone_surrogate_and_an_unknown_field_are_422(env) -> None:  # type: ignore[no-untyped-def]
    client, h, _ = env
    url = f"{API}/studies/{_study(client, h['owner'])}"
    raw = '{"note": "half \\ud800 a pair"}'  # valid JSON, not UTF-8 once decoded
    r = client.patch(url, content=raw, headers={**h["owner"], "Content-Type": "application/json"})
    assert r.status_code == 422 and r.json()["error"]["fields"][0]["field"] == "note", r.text
    reason = r.json()["error"]["fields"][0]["reason"]
    assert "surrogate" in reason or "unicode" in reason, reason
    r = client.patch(url, json={"note": "ok", "name": "renamed"}, headers=h["owner"])
    assert r.status_code == 422 and r.json()["error"]["fields"][0]["field"] == "name", r.text


@pytest.mark.parametrize("kind", ["studies", "controllers"])
def test_only_the_owner_or_an_admin_writes_notes(env, kind: str) -> None:  # type: ignore[no-untyped-def]
    client, h, _ = env
    ident = _study(client, h["owner"]) if kind == "studies" else _controller(client, h["owner"])
    url = f"{API}/{kind}/{ident}"
    assert client.patch(url, json={"note": "x"}).status_code == 401
    assert client.patch(url, json={"note": "x"}, headers=h["reader"]).status_code == 403  # no write scope
    r = client.patch(url, json={"note": "x"}, headers=h["other"])
    assert r.status_code == 403 and "another API key" in r.json()["error"]["message"]
    assert client.patch(f"{API}/{kind}/999999", json={"note": "x"}, headers=h["owner"]).status_code == 404
    assert client.get(url, headers=h["reader"]).json()["note"] == ""
    # The packaged manual controller belongs to no key: only an admin may annotate it.
    if kind == "controllers":
        manual = client.get(f"{API}/controllers?source=manual", headers=h["reader"]).json()["data"][0]["id"]
        assert (
            client.patch(f"{API}/controllers/{manual}", json={"note": "x"}, headers=h["owner"]).status_code
            == 403
        )
        assert (
            client.patch(
                f"{API}/controllers/{manual}", json={"note": "paper"}, headers=h["admin"]
            ).status_code
            == 200
        )


def test_cli_sets_and_shows_a_study_note(env, capsys: pytest.CaptureFixture[str]) -> None:  # type: ignore[no-untyped-def]
    from services.cli import main

    client, h, store = env
    ident = _study(client, h["owner"])
    db = ["--db", store.url]
    assert main(["studies", "note", str(ident), "two\nlines", *db]) == 0
    assert capsys.readouterr().out.strip() == f"study {ident}: note set (9 characters)"
    assert client.get(f"{API}/studies/{ident}", headers=h["reader"]).json()["note"] == "two\nlines"
    assert main(["studies", "show", str(ident), "--json", *db]) == 0
    assert json.loads(capsys.readouterr().out)["note"] == "two\nlines"
    assert main(["studies", "show", str(ident), *db]) == 0
    out = capsys.readouterr().out
    assert "            note: two\n" in out and "\n                  lines\n" in out
    # Bad input: one line on stderr, exit 2, nothing written.
    assert main(["studies", "note", str(ident), "bad\x1b", *db]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "note: contains the control character U+001B" in err
    assert client.get(f"{API}/studies/{ident}", headers=h["reader"]).json()["note"] == "two\nlines"
