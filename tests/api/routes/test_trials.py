"""Trials: listing (sort, filter, select fields, pagination) and one trial, with 404s."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import update

from hushtune.names import GAIN_NAMES
from services.store.models import Study, Trial
from tests.api.conftest import MINIMAL_SPEC, Keys
from tests.api.helpers import GAINS, add_trials

API = "/api/v1"


def _study_with_trials(client: TestClient, keys: Keys) -> tuple[int, list[int], list[float | None]]:
    sid = client.post(f"{API}/studies", json=MINIMAL_SPEC, headers=keys.owner).json()["id"]
    costs = [5.0, 3.0, None, 9.0, 1.0, 4.0]
    statuses = ["complete", "complete", "pending", "complete", "complete", "failed"]
    ids = add_trials(client.app.state.store, sid, costs, statuses=statuses)
    return sid, ids, costs


def test_sort_filter_fields_and_pages(client: TestClient, keys: Keys) -> None:
    sid, _, costs = _study_with_trials(client, keys)
    url = f"{API}/studies/{sid}/trials"
    page = client.get(url, headers=keys.reader).json()
    assert page["count"] == 6 and [t["number"] for t in page["data"]] == [0, 1, 2, 3, 4, 5]
    assert set(page["data"][0]) == {"id", "number", "generation", "status", "cost", "completed_at"}
    by_cost = client.get(f"{url}?sort=cost", headers=keys.reader).json()["data"]
    assert [t["number"] for t in by_cost] == [4, 1, 5, 0, 3, 2]  # unfinished (no cost) last
    desc = client.get(f"{url}?sort=-number&limit=2", headers=keys.reader).json()
    assert [t["number"] for t in desc["data"]] == [5, 4] and desc["next_offset"] == 2
    done = client.get(f"{url}?status=complete&fields=number,cost,terms,gains", headers=keys.reader).json()
    assert done["count"] == 4
    row = done["data"][0]
    assert set(row) == {"number", "cost", "terms", "gains"}
    assert sum(row["terms"].values()) == pytest.approx(costs[0])
    assert list(row["gains"]) == list(GAIN_NAMES)
    assert client.get(f"{url}?offset=4&limit=10", headers=keys.reader).json()["next_offset"] is None


def test_bad_listing_parameters_are_422(client: TestClient, keys: Keys) -> None:
    sid, _, _ = _study_with_trials(client, keys)
    url = f"{API}/studies/{sid}/trials"
    for query, field in (
        ("fields=number,password", "fields"),
        ("sort=speed", "sort"),
        ("limit=0", "limit"),
        ("limit=100000", "limit"),
        ("status=done", "status"),
        ("offset=-1", "offset"),
    ):
        r = client.get(f"{url}?{query}", headers=keys.reader)
        assert r.status_code == 422, query
        assert r.json()["error"]["fields"][0]["field"] == field
        assert r.json()["error"]["fields"][0]["location"] == "query", query
    assert client.get(f"{API}/studies/999/trials", headers=keys.reader).status_code == 404
    assert client.get(url).status_code == 401


def test_one_trial_in_full(client: TestClient, keys: Keys) -> None:
    sid, ids, _ = _study_with_trials(client, keys)
    t = client.get(f"{API}/trials/{ids[1]}", headers=keys.reader).json()
    assert t["study_id"] == sid and t["number"] == 1 and t["cost"] == 3.0 and t["status"] == "complete"
    assert t["gains"]["kp_pos"] == GAINS[0] * 1.002
    assert set(t["terms"]) >= {"mission_time", "noise", "power"} and t["attempts"] == 1
    assert t["timings"]["completed_at"] is not None and t["indicators"]["mission_time_s"] == 60.0
    assert client.get(f"{API}/trials/99999", headers=keys.reader).status_code == 404
    assert client.get(f"{API}/trials/0", headers=keys.reader).status_code == 422
    assert client.get(f"{API}/trials/{ids[1]}", headers=keys.writer_only).status_code == 403


def test_trial_costs_whole_then_downsampled_to_each_runs_extremes(client: TestClient, keys: Keys) -> None:
    sid = client.post(f"{API}/studies", json=MINIMAL_SPEC, headers=keys.owner).json()["id"]
    n = 103
    costs: list[float | None] = [float((i * 37) % 101) + 1.0 for i in range(n)]
    costs[50] = None  # pending: never drawn
    add_trials(client.app.state.store, sid, costs)
    url = f"{API}/studies/{sid}/trial-costs"
    whole = client.get(url, headers=keys.reader).json()
    done = [(i, c) for i, c in enumerate(costs) if c is not None]
    assert whole["count"] == n - 1 and not whole["downsampled"]
    assert list(zip(whole["number"], whole["cost"], strict=True)) == done
    assert whole["elapsed_s"] == [0.5 * (i + 1) for i, _ in done]  # add_trials' active seconds
    small = client.get(f"{url}?points=20", headers=keys.reader).json()
    assert small["count"] == n - 1 and small["downsampled"] and len(small["number"]) <= 20
    # Runs of ceil(103 / 10) = 11 numbers; each keeps its cheapest and its costliest trial.
    want: set[tuple[int, float]] = set()
    for start in range(0, n, 11):
        run = [(i, c) for i, c in done if start <= i < start + 11]
        want |= {min(run, key=lambda t: (t[1], t[0])), max(run, key=lambda t: (t[1], -t[0]))}
    assert list(zip(small["number"], small["cost"], strict=True)) == sorted(want)
    # The pending trial finishes (the counters move with it): the cached answer is not served again.
    with client.app.state.store.transaction(write=True) as session:
        session.execute(
            update(Trial).where(Trial.study_id == sid, Trial.number == 50).values(status="complete", cost=0.5)
        )
        session.execute(update(Study).where(Study.id == sid).values(n_complete=Study.n_complete + 1))
    again = client.get(url, headers=keys.reader).json()
    assert again["count"] == n and (50, 0.5) in zip(again["number"], again["cost"], strict=True)
    assert client.get(f"{url}?points=1", headers=keys.reader).status_code == 422
    assert client.get(f"{API}/studies/999/trial-costs", headers=keys.reader).status_code == 404
