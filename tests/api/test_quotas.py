"""Quotas on every way of creating work: studies, campaigns, controller evaluations, event streams.

Each refusal is 429 with the common error body and a `Retry-After`, and writes nothing. The work
quotas are checked in the write transaction with the key's row locked, so concurrent requests of
one key cannot overshoot them together (threads below, on SQLite and on PostgreSQL).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from pathlib import Path

import httpx
import pytest
from fastapi.testclient import TestClient
from sqlalchemy import func, select, update

from api.app import create_app
from api.settings import ApiSettings
from hushtune.errors import QuotaExceeded
from services.catalog import MANUAL_CONTROLLER, seed
from services.jobs import queries as jobs
from services.keys import create_key
from services.store import queries as store_queries
from services.store.db import Store
from services.store.models import Campaign, ControllerEvaluation, Study
from services.store.testing import backend_store
from services.studies import campaigns
from services.studies.service import TooManyStudies, create_study
from services.studies.spec import StudySpec
from tests.api.conftest import MINIMAL_SPEC, Keys
from tests.api.helpers import live_api

API = "/api/v1"


def _count(store: Store, model: type) -> int:
    with store.transaction() as s:
        return int(s.scalar(select(func.count()).select_from(model)) or 0)


def _quota_app(settings: ApiSettings, store: Store, **limits: int) -> TestClient:
    return TestClient(create_app(settings.model_copy(update={"api_retry_after_s": 7, **limits}), store))


def _is_quota_refusal(r: httpx.Response) -> bool:
    err = r.json()["error"]
    return r.status_code == 429 and err["code"] == "too_many_requests" and r.headers["retry-after"] == "7"


def test_a_campaign_counts_all_its_studies_against_the_quota(settings, store, keys: Keys) -> None:
    with _quota_app(settings, store, api_max_concurrent_studies_per_key=5) as c:
        for i in range(2):
            assert (
                c.post(
                    f"{API}/studies", json={**MINIMAL_SPEC, "name": f"s{i}"}, headers=keys.owner
                ).status_code
                == 201
            )
        four = {
            "name": "four",
            "cases": [1, 2],
            "algorithms": ["gwo", "pso"],
            "budget": {"max_evaluations": 10},
        }
        r = c.post(f"{API}/campaigns", json=four, headers=keys.owner)
        assert _is_quota_refusal(r), r.text
        assert "2 unfinished studies (limit 5; this request adds 4)" in r.json()["error"]["message"]
        # All or nothing: neither the campaign nor any of its studies was written.
        assert _count(store, Campaign) == 0 and _count(store, Study) == 2
        three = {**four, "name": "three", "cases": [1], "algorithms": ["gwo", "pso", "random"]}
        r = c.post(f"{API}/campaigns", json=three, headers=keys.owner)
        assert r.status_code == 201, r.text
        assert _is_quota_refusal(c.post(f"{API}/studies", json=MINIMAL_SPEC, headers=keys.owner))
        # Another key has its own quota, an admin has none, and finishing work frees room.
        assert c.post(f"{API}/campaigns", json=four, headers=keys.other).status_code == 201
        assert c.post(f"{API}/campaigns", json={**four, "name": "a"}, headers=keys.admin).status_code == 201
        assert c.post(f"{API}/campaigns/{r.json()['id']}/cancel", headers=keys.owner).status_code == 200
        assert c.post(f"{API}/studies", json=MINIMAL_SPEC, headers=keys.owner).status_code == 201


def test_unfinished_controller_evaluations_per_key_are_capped(settings, store, keys: Keys) -> None:
    with _quota_app(settings, store, api_max_unfinished_evaluations_per_key=2) as c:
        cid = c.get(f"{API}/controllers?source=manual", headers=keys.reader).json()["data"][0]["id"]
        url = f"{API}/controllers/{cid}/evaluations"
        ids = [c.post(url, json={"seeds": [k]}, headers=keys.owner).json()["id"] for k in range(2)]
        r = c.post(url, json={"seeds": [5]}, headers=keys.owner)
        assert _is_quota_refusal(r), r.text
        assert _count(store, ControllerEvaluation) == 2
        assert c.post(url, json={"seeds": [5]}, headers=keys.other).status_code == 202
        assert c.post(url, json={"seeds": [5]}, headers=keys.admin).status_code == 202
        with store.transaction(write=True) as s:
            s.execute(
                update(ControllerEvaluation)
                .where(ControllerEvaluation.id == ids[0])
                .values(status="complete")
            )
        assert c.post(url, json={"seeds": [5]}, headers=keys.owner).status_code == 202


def test_open_event_streams_per_key_are_capped(settings, store, keys: Keys) -> None:
    app = create_app(
        settings.model_copy(update={"api_max_streams_per_key": 2, "api_retry_after_s": 7}), store
    )
    with TestClient(app) as c:
        sid = c.post(f"{API}/studies", json=MINIMAL_SPEC, headers=keys.owner).json()["id"]  # stays queued
    url_of = lambda base: f"{base}{API}/studies/{sid}/events"  # noqa: E731
    with live_api(app) as base, httpx.Client(timeout=10) as a, httpx.Client(timeout=10) as b:
        with (
            a.stream("GET", url_of(base), headers=keys.owner) as s1,
            b.stream("GET", url_of(base), headers=keys.owner) as s2,
        ):
            # Hold the readers: dropping one closes its connection, which ends its stream.
            readers = [s.iter_raw() for s in (s1, s2)]
            assert [s.status_code for s in (s1, s2)] == [200, 200]
            assert all(next(it).startswith(b": hushtune") for it in readers)  # open and counted
            r = httpx.get(url_of(base), headers=keys.owner, timeout=10)
            assert _is_quota_refusal(r), r.text
            with httpx.stream("GET", url_of(base), headers=keys.reader, timeout=10) as other:
                assert other.status_code == 200  # another key has its own slots
        # Both streams closed by the client: their slots come back as the server notices.
        deadline = time.monotonic() + 10
        while app.state.streams.held(f"key:{keys.ids['owner']}") and time.monotonic() < deadline:
            time.sleep(0.05)
        assert app.state.streams.held(f"key:{keys.ids['owner']}") == 0
        with httpx.stream("GET", url_of(base), headers=keys.owner, timeout=10) as again:
            assert again.status_code == 200


# --- Concurrency: the quotas hold when a key's requests race (service layer, both databases) ---


def _race(n: int, work: Callable[[], object]) -> tuple[int, int]:
    """Run `work` in `n` threads released together; return (succeeded, refused by a quota)."""
    barrier = threading.Barrier(n)
    outcomes: list[str] = []

    def run() -> None:
        barrier.wait()
        try:
            work()
            outcomes.append("ok")
        except QuotaExceeded:
            outcomes.append("refused")
        except Exception as exc:
            outcomes.append(repr(exc))

    threads = [threading.Thread(target=run) for _ in range(n)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    assert set(outcomes) <= {"ok", "refused"}, outcomes
    return outcomes.count("ok"), outcomes.count("refused")


@pytest.mark.parametrize("backend", ["sqlite", "postgresql"])
def test_concurrent_requests_of_one_key_cannot_overshoot_a_quota(backend: str, tmp_path: Path) -> None:
    with backend_store(backend, tmp_path) as store:
        seed(store)
        _, key = create_key(store, "racer", "read,write")
        spec = StudySpec.model_validate({**MINIMAL_SPEC, "warm_start": None})

        def one_study() -> None:
            with store.transaction(write=True) as s:
                create_study(s, spec, owner_key_id=key.id, max_unfinished=3)

        assert _race(8, one_study) == (3, 5)
        items = campaigns.expand(name="c", cases=[1], algorithms=["gwo", "pso"])

        def one_campaign() -> None:
            with store.transaction(write=True) as s:
                campaigns.create_campaign(
                    s, name="c", description="", spec={}, items=items, owner_key_id=key.id,
                    explicit=False, max_unfinished=8,
                )  # fmt: skip

        assert _race(6, one_campaign) == (2, 4)  # 3 studies + 2 x 2 = 7; a third would make 9
        with store.transaction() as s:
            assert s.scalar(select(func.count()).select_from(Study).where(Study.owner_key_id == key.id)) == 7
        with store.transaction() as s:
            manual = store_queries.controller_named(s, MANUAL_CONTROLLER)
            assert manual is not None
            cid = manual.id

        def one_evaluation() -> None:
            with store.transaction(write=True) as s:
                jobs.create_evaluation(s, cid, seeds=[0], owner_key_id=key.id, max_unfinished=2)

        assert _race(6, one_evaluation) == (2, 4)
        assert _count(store, ControllerEvaluation) == 2
        # The refusal names the limit; it is a TooManyStudies for studies.
        with (
            pytest.raises(TooManyStudies, match=r"7 unfinished studies \(limit 3\)"),
            store.transaction(write=True) as s,
        ):
            create_study(s, spec, owner_key_id=key.id, max_unfinished=3)


def test_an_over_quota_request_runs_no_ziegler_nichols_procedure(settings, store, keys: Keys) -> None:
    # The procedure takes seconds of simulation; a request the quota refuses must not start it.
    zn_study = {**MINIMAL_SPEC, "name": "zn", "warm_start": "ziegler-nichols"}
    zn_campaign = {"name": "zn", "studies": [zn_study], "budget": None}
    with _quota_app(settings, store, api_max_concurrent_studies_per_key=1) as c:
        assert c.post(f"{API}/studies", json=MINIMAL_SPEC, headers=keys.owner).status_code == 201
        assert _is_quota_refusal(c.post(f"{API}/studies", json=zn_study, headers=keys.owner))
        assert _is_quota_refusal(c.post(f"{API}/campaigns", json=zn_campaign, headers=keys.owner))
    with store.transaction() as s:
        assert store_queries.ziegler_nichols_controller(s) is None
    assert _count(store, Study) == 1 and _count(store, Campaign) == 0
