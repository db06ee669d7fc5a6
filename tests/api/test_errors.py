"""The one mapping of errors to HTTP (`api/errors.py`): field locations, request ids, quota headers."""

from __future__ import annotations

import re

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import update

from api.errors import domain_response, located
from hushtune.errors import FieldError, QuotaExceeded
from services.store.models import ControllerEvaluation
from tests.api.conftest import Keys

API = "/api/v1"


def test_a_field_error_is_located_where_the_route_says(client: TestClient, keys: Keys) -> None:
    cid = client.get(f"{API}/controllers?source=manual", headers=keys.reader).json()["data"][0]["id"]
    ev = client.post(
        f"{API}/controllers/{cid}/evaluations", json={"seeds": [3, 4]}, headers=keys.owner
    ).json()
    r = client.get(f"{API}/evaluations/{ev['id']}/trace", headers=keys.reader)
    assert r.status_code == 409 and r.json()["error"]["code"] == "conflict"  # not flown yet
    with client.app.state.store.transaction(write=True) as s:
        s.execute(
            update(ControllerEvaluation).where(ControllerEvaluation.id == ev["id"]).values(status="complete")
        )
    for part in ("trace", "noise-map"):
        r = client.get(f"{API}/evaluations/{ev['id']}/{part}?seed=9", headers=keys.reader)
        assert r.status_code == 422, r.text
        assert r.json()["error"]["fields"] == [
            {"field": "seed", "location": "query", "reason": "seed 9 was not flown; choose one of [3, 4]",
             "type": "value_error"}
        ]  # fmt: skip
    # A body field of the same request family stays in the body; unknown ids are 404.
    r = client.post(f"{API}/controllers/{cid}/evaluations", json={"seeds": [1, 1]}, headers=keys.owner)
    assert r.status_code == 422 and r.json()["error"]["fields"][0] | {"reason": ""} == {
        "field": "seeds", "location": "body", "reason": "", "type": "value_error"}  # fmt: skip
    assert client.get(f"{API}/evaluations/999", headers=keys.reader).json()["error"]["code"] == "not_found"


def test_located_only_relocates_the_fields_it_names() -> None:
    with pytest.raises(FieldError) as caught, located("query", "seed"):
        raise FieldError("seed.0", "bad")
    assert getattr(caught.value, "location", None) == "query"
    with pytest.raises(FieldError) as caught, located("query", "seed"):
        raise FieldError("seeds", "bad")
    assert not hasattr(caught.value, "location")
    assert domain_response(caught.value).body.count(b'"location":"body"') == 1


def test_a_quota_refusal_is_429_with_retry_after() -> None:
    r = domain_response(QuotaExceeded("unfinished studies", 3, 2, 4), retry_after_s=12)
    assert r.status_code == 429 and r.headers["retry-after"] == "12"
    assert b"this key already has 3 unfinished studies (limit 4; this request adds 2)" in r.body


def test_every_answer_carries_a_request_id(client: TestClient, keys: Keys) -> None:
    given = {"X-Request-ID": "client-chosen.id:42"}
    for r in (
        client.get(f"{API}/studies", headers={**keys.reader, **given}),
        client.get(f"{API}/studies", headers=given),  # 401
        client.post(f"{API}/studies", content=b"x" * (300 * 1024), headers={**keys.owner, **given}),  # 413
        client.get("/health", headers=given),
    ):
        assert r.headers["x-request-id"] == "client-chosen.id:42", (r.status_code, r.headers)
    ids = set()
    for unusable in (None, "", "has space", "x" * 129, "line\nbreak"):
        headers = {} if unusable is None else {"X-Request-ID": unusable}
        try:
            r = client.get(f"{API}/studies", headers={**keys.reader, **headers})
        except Exception:
            continue
        assert re.fullmatch(r"[0-9a-f]{32}", r.headers["x-request-id"]), unusable
        ids.add(r.headers["x-request-id"])
    assert len(ids) >= 4  # a fresh id each time
