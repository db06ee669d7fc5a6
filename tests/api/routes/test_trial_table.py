"""The trial table's endpoints on SQLite and PostgreSQL: listing filters and sorts, paging bounds,
422s naming the field, the CSV/JSON export against the stored rows, gain importances, aborted flags.

Independent truths: the rows as written (read back through the ORM, not through the code under
test), Python's sort and filter over them, and a cost built from two known gains.
"""

from __future__ import annotations

import csv
import io
import json
import math
import random
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import select

from api.app import create_app
from api.settings import ApiSettings
from hushtune.names import GAIN_NAMES, METRIC_NAMES, TERM_NAMES
from services.keys import create_key
from services.store.models import Study, Trial
from services.store.testing import backend_store

API = "/api/v1"
N = 240
REASONS = ("attitude_divergence", "no_movement", "distance_divergence")


@pytest.fixture(params=["sqlite", pytest.param("postgresql", marks=pytest.mark.integration)])
def env(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[tuple[TestClient, dict[str, str], int]]:
    """A client on a fresh database of either backend, a read key, and a study of N seeded trials."""
    with backend_store(request.param, tmp_path) as store:
        key, _ = create_key(store, "reader", "read")
        sid = _seed(store)
        url = str(store.engine.url.render_as_string(hide_password=False))
        with TestClient(create_app(ApiSettings(database_url=url), store)) as client:
            yield client, {"Authorization": f"Bearer {key}"}, sid


def _seed(store: Any) -> int:
    rng = random.Random(5)
    with store.transaction(write=True) as s:
        st = Study(
            name="table", algorithm="random", spec={}, scenario={}, scenario_key="k", seed=0, batch_size=1
        )
        s.add(st)
        s.flush()
        for i in range(N):
            status = "complete" if i % 11 else rng.choice(["failed", "pending"])
            done = status == "complete"
            gains = [rng.random() for _ in range(15)]
            # The cost depends on gains 0 (kp_pos) and 4 (ki_alt) only, on a log scale.
            cost = math.exp(3.0 * gains[0] + 1.5 * gains[4] ** 2 + 0.1 * rng.random()) if done else None
            if status == "failed":
                cost = 1e6
            s.add(
                Trial(
                    study_id=st.id,
                    number=i,
                    generation=i // 20,
                    gains=gains,
                    seed=i,
                    status=status,
                    attempts=1,
                    cost=cost,
                    abort_reason=rng.choice([None, None, None, *REASONS]) if done else None,
                    error="worker lost twice" if status == "failed" else None,
                    elapsed_s=0.25 * (i + 1) if cost is not None else None,
                    eval_wall_time_s=0.01 * (i % 7) if done else None,
                    mission_time_s=50.0 + i if done else None,
                    waypoints_reached=i % 5 if done else None,
                    **{t: (round(rng.random() * 5, 3) if done else None) for t in TERM_NAMES},
                )
            )
        s.flush()
        statuses = list(s.scalars(select(Trial.status).where(Trial.study_id == st.id)))
        st.n_complete, st.n_failed = statuses.count("complete"), statuses.count("failed")  # the counters
        return st.id


def _stored(client: TestClient, sid: int) -> dict[int, Trial]:
    with client.app.state.store.transaction() as s:
        return {t.number: t for t in s.scalars(select(Trial).where(Trial.study_id == sid))}


def _ref(stored: dict[int, Trial], sort: str, keep: Any = lambda t: True) -> list[int]:
    name, desc = sort.lstrip("-"), sort.startswith("-")
    chosen = [t for t in stored.values() if keep(t)]
    valued = sorted(
        (t for t in chosen if getattr(t, name) is not None),
        key=lambda t: (getattr(t, name), t.number),
        reverse=desc,
    )
    rest = sorted((t for t in chosen if getattr(t, name) is None), key=lambda t: t.number)
    return [t.number for t in valued + rest]


def _all_pages(client: TestClient, h: dict[str, str], url: str, limit: int = 50) -> tuple[list[int], int]:
    out, offset, count = [], 0, -1
    while offset is not None:
        page = client.get(f"{url}&fields=number&limit={limit}&offset={offset}", headers=h).json()
        out += [t["number"] for t in page["data"]]
        offset, count = page["next_offset"], page["count"]
    return out, count


def test_listing_sorts_filters_and_pages(env: tuple[TestClient, dict[str, str], int]) -> None:
    client, h, sid = env
    stored = _stored(client, sid)
    url = f"{API}/studies/{sid}/trials"
    cases = [
        ("sort=-noise", lambda t: True),
        ("sort=status", lambda t: True),
        ("sort=-elapsed_s&aborted=true", lambda t: t.abort_reason is not None),
        (
            "sort=cost&status=complete&aborted=false",
            lambda t: t.status == "complete" and t.abort_reason is None,
        ),
        ("sort=-cost&cost_min=5&cost_max=20", lambda t: t.cost is not None and 5 <= t.cost <= 20),
        ("sort=abort_reason&reason=DIVERGENCE", lambda t: "divergence" in (t.abort_reason or "")),
        ("sort=number&reason=lost", lambda t: t.error is not None),
    ]
    for query, keep in cases:
        got, count = _all_pages(client, h, f"{url}?{query}", limit=37)
        want = _ref(stored, query.split("&")[0].removeprefix("sort="), keep)
        assert got == want and count == len(want), query
    # Rows carry the table's fields; a clicked row's gains are the stored ones.
    page = client.get(
        f"{url}?sort=-cost&limit=3&fields=number,status,cost,terms,abort_reason,elapsed_s,evaluation_s,gains",
        headers=h,
    )
    row = page.json()["data"][0]
    t = stored[row["number"]]
    assert (
        row["cost"] == t.cost
        and row["terms"]["noise"] == t.noise
        and row["evaluation_s"] == t.eval_wall_time_s
    )
    assert list(row["gains"].values()) == t.gains and list(row["gains"]) == list(GAIN_NAMES)
    # Paging bounds: past the end is an empty last page; the largest page is 1000.
    end = client.get(f"{url}?offset={N}&limit=10", headers=h).json()
    assert end["data"] == [] and end["next_offset"] is None and end["count"] == N
    assert len(client.get(f"{url}?limit=1000", headers=h).json()["data"]) == N


@pytest.mark.parametrize(
    ("path", "query", "field"),
    [
        ("trials", "sort=speed", "sort"),
        ("trials", "sort=-", "sort"),
        ("trials", "cost_min=cheap", "cost_min"),
        ("trials", "cost_min=nan", "cost_min"),
        ("trials", "cost_max=inf", "cost_max"),
        ("trials", "cost_min=5&cost_max=1", "cost_max"),
        ("trials", "aborted=maybe", "aborted"),
        ("trials", "reason=" + "x" * 201, "reason"),
        ("trials", "limit=1001", "limit"),
        ("trials", "offset=-1", "offset"),
        ("trials/export", "format=xml", "format"),
        ("trials/export", "sort=gains", "sort"),
        ("trials/export", "cost_min=3&cost_max=2", "cost_max"),
        ("importances", "bins=1", "bins"),
        ("importances", "scale=cubic", "scale"),
        ("importances", "bins=65", "bins"),
    ],
)
def test_bad_parameters_are_422_naming_the_field(
    env: tuple[TestClient, dict[str, str], int], path: str, query: str, field: str
) -> None:
    client, h, sid = env
    r = client.get(f"{API}/studies/{sid}/{path}?{query}", headers=h)
    assert r.status_code == 422, (query, r.text)
    err = r.json()["error"]["fields"][0]
    assert err["field"] == field and err["location"] == "query", (query, err)


def test_missing_study_and_no_key(env: tuple[TestClient, dict[str, str], int]) -> None:
    client, h, sid = env
    for path in ("trials", "trials/export", "importances"):
        assert client.get(f"{API}/studies/{sid + 50}/{path}", headers=h).status_code == 404, path
        assert client.get(f"{API}/studies/{sid}/{path}").status_code == 401, path


def _num(cell: str) -> float | None:
    return None if cell == "" else float(cell)


def test_export_holds_the_stored_trials(env: tuple[TestClient, dict[str, str], int]) -> None:
    client, h, sid = env
    stored = _stored(client, sid)
    r = client.get(f"{API}/studies/{sid}/trials/export?format=csv", headers=h)
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    assert f'filename="study-{sid}-trials.csv"' in r.headers["content-disposition"]
    rows = list(csv.DictReader(io.StringIO(r.text)))
    header = list(rows[0])
    # The 15 gains are named columns in the documented (vector) order, after the terms and indicators.
    assert (
        header[-15:] == list(GAIN_NAMES)
        and set(TERM_NAMES) <= set(header)
        and set(METRIC_NAMES) <= set(header)
    )
    assert [int(x["number"]) for x in rows] == list(range(N))
    for x in rows:
        t = stored[int(x["number"])]
        assert x["status"] == t.status and _num(x["cost"]) == t.cost
        assert [float(x[g]) for g in GAIN_NAMES] == t.gains  # exact: floats round-trip through repr
        assert [_num(x[term]) for term in TERM_NAMES] == [getattr(t, term) for term in TERM_NAMES]
        assert (x["abort_reason"] or None) == t.abort_reason and (x["error"] or None) == t.error
        assert _num(x["elapsed_s"]) == t.elapsed_s and _num(x["evaluation_s"]) == t.eval_wall_time_s
        assert _num(x["waypoints_reached"]) == t.waypoints_reached
    # JSON, filtered and sorted as the listing: the same trials in the same order, nested by name.
    query = "sort=-cost&aborted=true&cost_min=3"
    r = client.get(f"{API}/studies/{sid}/trials/export?format=json&{query}", headers=h)
    assert r.status_code == 200 and r.headers["content-type"] == "application/json"
    records = r.json()
    listed, count = _all_pages(client, h, f"{API}/studies/{sid}/trials?{query}")
    assert [x["number"] for x in records] == listed and len(records) == count > 0
    for x in records:
        t = stored[x["number"]]
        assert x["abort_reason"] == t.abort_reason and x["cost"] == t.cost >= 3
        assert list(x["gains"]) == list(GAIN_NAMES) and list(x["gains"].values()) == t.gains
        assert x["terms"] == {term: getattr(t, term) for term in TERM_NAMES}
    empty = client.get(f"{API}/studies/{sid}/trials/export?format=json&cost_min=1e9", headers=h)
    assert json.loads(empty.text) == []
    assert client.get(f"{API}/studies/{sid}/trials/export?format=csv&cost_min=1e9", headers=h).text == (
        ",".join(header) + "\n"
    )


def test_importances_name_the_gains_the_cost_depends_on(env: tuple[TestClient, dict[str, str], int]) -> None:
    client, h, sid = env
    r = client.get(f"{API}/studies/{sid}/importances?bins=8", headers=h)
    assert r.status_code == 200, r.text
    body = r.json()
    assert (
        body["trials_used"] == body["trials_complete"] == N - len(range(0, N, 11)) and body["scale"] == "log"
    )
    ranked = [g["gain"] for g in body["data"]]
    assert ranked[:2] == ["kp_pos", "ki_alt"] and sorted(ranked) == sorted(GAIN_NAMES)
    assert sum(g["importance"] for g in body["data"]) == pytest.approx(1.0)
    # Var(3 x0) = 0.75 and Var(1.5 x4^2) = 0.2 of log cost: kp_pos explains most, ki_alt the next share.
    shares = {g["gain"]: g["first_order"] for g in body["data"]}
    assert shares["kp_pos"] > 0.6 and 0.08 < shares["ki_alt"] < 0.35
    assert all(v < 0.08 for g, v in shares.items() if g not in ("kp_pos", "ki_alt"))


def test_trial_costs_flag_aborted_flights(env: tuple[TestClient, dict[str, str], int]) -> None:
    client, h, sid = env
    stored = _stored(client, sid)
    tc = client.get(f"{API}/studies/{sid}/trial-costs", headers=h).json()
    assert len(tc["abort_reason"]) == len(tc["number"]) == tc["count"]
    assert [stored[n].abort_reason for n in tc["number"]] == tc["abort_reason"]
    assert any(tc["abort_reason"])
