"""`/campaigns`: paper cases x algorithms in one transaction, listing, summary (Tables 4-5)."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import update

from services.store.models import Study
from tests.api.conftest import Keys

API = "/api/v1"


def test_cases_times_algorithms_and_summary(client: TestClient, keys: Keys) -> None:
    body = {
        "name": "paper",
        "cases": [1, 2, 3],
        "algorithms": ["gwo", "pso"],
        "budget": {"max_evaluations": 12},
    }
    r = client.post(f"{API}/campaigns", json=body, headers=keys.owner)
    assert r.status_code == 201, r.text
    camp = r.json()
    assert len(camp["study_ids"]) == 6 and camp["status_counts"] == {"queued": 6}
    studies = [client.get(f"{API}/studies/{i}", headers=keys.reader).json() for i in camp["study_ids"]]
    case1 = [s for s in studies if s["name"].startswith("paper-case1")]
    assert {s["spec"]["search_box"] for s in case1} == {"wide"} and all(
        s["spec"]["warm_start"] is None for s in case1
    )
    case3 = [s for s in studies if s["name"].startswith("paper-case3")]
    assert all(s["spec"]["turbulence"]["enabled"] for s in case3)
    assert all(s["campaign_id"] == camp["id"] for s in studies)
    listed = client.get(f"{API}/studies?campaign_id={camp['id']}", headers=keys.reader).json()
    assert listed["count"] == 6
    # Pretend the studies ran: best costs and timings, then read the tables.
    store = client.app.state.store
    with store.transaction(write=True) as s:
        for k, sid in enumerate(camp["study_ids"]):
            s.execute(
                update(Study)
                .where(Study.id == sid)
                .values(
                    status="completed",
                    best_cost=100.0 + k,
                    n_complete=12,
                    active_seconds=24.0,
                    sim_seconds=18.0,
                )
            )
    summ = client.get(f"{API}/campaigns/{camp['id']}/summary", headers=keys.reader).json()
    assert summ["cases"] == ["1", "2", "3"] and summ["algorithms"] == ["gwo", "pso"]
    cell = {(c["case"], c["algorithm"]): c["best_cost"] for c in summ["best_cost"]}
    assert cell[("1", "gwo")] == 100.0 and cell[("3", "pso")] == 105.0
    timing = {t["algorithm"]: t for t in summ["timing"]}
    assert timing["gwo"]["evaluations"] == 36
    assert timing["gwo"]["seconds_per_evaluation"] == pytest.approx(2.0)
    assert timing["gwo"]["overhead_seconds_per_evaluation"] == pytest.approx(0.5)
    assert client.get(f"{API}/campaigns", headers=keys.reader).json()["count"] == 1
    assert client.get(f"{API}/campaigns/999/summary", headers=keys.reader).status_code == 404
    assert client.get(f"{API}/campaigns/999", headers=keys.reader).status_code == 404


def test_explicit_studies_all_or_nothing(client: TestClient, keys: Keys) -> None:
    good = {"name": "a", "algorithm": "random", "budget": {"max_evaluations": 5}}
    bad = {"name": "b", "algorithm": "random", "mission": "atlantis", "budget": {"max_evaluations": 5}}
    r = client.post(f"{API}/campaigns", json={"name": "c", "studies": [good, bad]}, headers=keys.owner)
    assert r.status_code == 422 and r.json()["error"]["fields"][0]["field"] == "studies.1.mission"
    assert client.get(f"{API}/studies", headers=keys.reader).json()["count"] == 0
    assert client.get(f"{API}/campaigns", headers=keys.reader).json()["count"] == 0
    r = client.post(f"{API}/campaigns", json={"name": "c", "studies": [good, good]}, headers=keys.owner)
    assert r.status_code == 201 and len(r.json()["study_ids"]) == 2


@pytest.mark.parametrize(
    "body",
    [
        {"name": "x"},
        {"name": "x", "cases": [1], "algorithms": []},
        {"name": "x", "cases": [4], "algorithms": ["gwo"]},
        {"name": "x", "cases": [1], "algorithms": ["gwo", "gwo"]},
        {"name": "x", "cases": [1], "algorithms": ["nelder-mead"]},
    ],
)
def test_bad_campaigns_are_422(client: TestClient, keys: Keys, body: dict) -> None:
    assert client.post(f"{API}/campaigns", json=body, headers=keys.owner).status_code == 422


def test_campaign_needs_write(client: TestClient, keys: Keys) -> None:
    body = {"name": "p", "cases": [2], "algorithms": ["gwo"]}
    assert client.post(f"{API}/campaigns", json=body, headers=keys.reader).status_code == 403
    assert client.post(f"{API}/campaigns", json=body).status_code == 401


def test_campaign_transitions_owner_only(client: TestClient, keys: Keys) -> None:
    body = {"name": "t", "cases": [2], "algorithms": ["gwo", "pso", "ga"], "budget": {"max_evaluations": 6}}
    camp = client.post(f"{API}/campaigns", json=body, headers=keys.owner).json()
    url = f"{API}/campaigns/{camp['id']}"
    assert client.post(f"{url}/pause", headers=keys.other).status_code == 403
    assert client.post(f"{API}/campaigns/999/pause", headers=keys.owner).status_code == 404
    assert client.post(f"{url}/pause", headers=keys.owner).json()["status_counts"] == {"paused": 3}
    assert client.post(f"{url}/resume", headers=keys.owner).json()["status_counts"] == {"queued": 3}
    store = client.app.state.store
    with store.transaction(write=True) as s:
        s.execute(update(Study).where(Study.id == camp["study_ids"][0]).values(status="completed"))
    counts = client.post(f"{url}/cancel", headers=keys.owner).json()["status_counts"]
    assert counts == {"completed": 1, "cancelled": 2}
    assert client.post(f"{url}/resume", headers=keys.owner).status_code == 409
