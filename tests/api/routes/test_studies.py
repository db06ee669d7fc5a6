"""`/studies`: each route for success, 404 and 403, bad input (422 naming the field), 409."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import update

from services.store.models import Study
from tests.api.conftest import MINIMAL_SPEC, Keys
from tests.api.helpers import add_trials, set_status, store_baseline

API = "/api/v1"


def _create(client: TestClient, headers: dict[str, str], **over: object) -> dict:
    r = client.post(f"{API}/studies", json={**MINIMAL_SPEC, **over}, headers=headers)
    assert r.status_code == 201, r.text
    return r.json()


def test_minimal_body_is_accepted_with_defaults(client: TestClient, keys: Keys) -> None:
    r = client.post(f"{API}/studies", json=MINIMAL_SPEC, headers=keys.owner)
    assert r.status_code == 201
    body = r.json()
    assert r.headers["location"] == f"{API}/studies/{body['id']}" == body["links"]["self"]
    assert body["status"] == "queued" and body["algorithm"] == "gwo"
    assert body["owner_key_id"] == keys.ids["owner"]
    assert body["spec"]["search_box"] == "bounded" and body["spec"]["turbulence"]["enabled"] is False
    assert body["progress"]["evaluations_done"] == 0 and body["progress"]["max_evaluations"] == 30
    assert client.get(body["links"]["self"], headers=keys.reader).json()["id"] == body["id"]


def _count(client: TestClient, keys: Keys) -> int:
    return client.get(f"{API}/studies", headers=keys.owner).json()["count"]


@pytest.mark.parametrize(
    ("patch", "field"),
    [
        ({"algorithm": "simplex"}, "algorithm"),
        ({"budget": {"max_evaluations": 0}}, "budget.max_evaluations"),
        ({"budget": {"max_evaluations": 10**9}}, "budget.max_evaluations"),
        ({"budget": {}}, "budget"),
        ({"search_box": {"lower": [1.0] * 15, "upper": [0.5] * 15}}, "search_box"),
        ({"warm_start": [1.0] * 14}, "warm_start"),
        ({"mission": [{"x": 0, "y": 0, "z": -5}]}, "mission.0"),
        ({"mission": [{"x": 1e9, "y": 0, "z": 5}]}, "mission.0"),
        ({"mission": "no_such_mission"}, "mission"),
        ({"seed": "abc"}, "seed"),
        ({"batch_size": 0}, "batch_size"),
        ({"name": ""}, "name"),
        ({"unexpected": 1}, "unexpected"),
        ({"warm_start": {"controller": "nope"}}, "warm_start.controller"),
        ({"settings": {"population": 1}}, "settings"),
        ({"settings": {"no_such_setting": 3}}, "settings"),
        ({"cost_weights": {"noise": -1.0}}, "cost_weights"),
    ],
)
def test_bad_input_is_422_naming_the_field_and_writes_nothing(
    client: TestClient, keys: Keys, patch: dict, field: str
) -> None:
    before = _count(client, keys)
    r = client.post(f"{API}/studies", json={**MINIMAL_SPEC, **patch}, headers=keys.owner)
    assert r.status_code == 422, r.text
    err = r.json()["error"]
    assert err["code"] == "validation_error"
    assert any(f["field"].startswith(field) for f in err["fields"]), err
    assert err["message"]
    assert _count(client, keys) == before


def test_non_finite_bounds_are_422(client: TestClient, keys: Keys) -> None:
    body = (
        '{"name":"d","algorithm":"gwo","budget":{"max_evaluations":5},'
        '"search_box":{"lower":[0,0,0,0,0,0,0,0,0,0,0,0,0,0,0],"upper":[1,1,1,1,1,1,1,1,1,1,1,1,1,1,Infinity]}}'
    )
    r = client.post(
        f"{API}/studies", content=body, headers={**keys.owner, "Content-Type": "application/json"}
    )
    assert r.status_code == 422
    assert any(f["field"].startswith(("search_box", "body")) for f in r.json()["error"]["fields"])


@pytest.mark.parametrize("body", [b"{bad json", b"[1, 2", b"null", b'"text"', b"[]"])
def test_malformed_or_wrong_type_bodies_are_422(client: TestClient, keys: Keys, body: bytes) -> None:
    r = client.post(
        f"{API}/studies", content=body, headers={**keys.owner, "Content-Type": "application/json"}
    )
    assert r.status_code == 422
    assert r.json()["error"]["fields"]


def test_oversized_body_is_413(client: TestClient, keys: Keys, settings) -> None:
    big = {
        **MINIMAL_SPEC,
        "name": "x" * 100,
        "settings": {"pad": "y" * 150},
        "pad": "z" * settings.api_max_body_bytes,
    }
    r = client.post(f"{API}/studies", json=big, headers=keys.owner)
    assert r.status_code == 413
    assert r.json()["error"]["code"] == "payload_too_large"


def test_list_filters_newest_first(client: TestClient, keys: Keys) -> None:
    a = _create(client, keys.owner, name="a")
    b = _create(client, keys.other, name="b", algorithm="pso")
    c = _create(client, keys.owner, name="c")
    set_status(client.app.state.store, a["id"], "completed")
    page = client.get(f"{API}/studies", headers=keys.reader).json()
    assert [s["id"] for s in page["data"]] == [c["id"], b["id"], a["id"]] and page["count"] == 3
    assert [
        s["id"] for s in client.get(f"{API}/studies?algorithm=pso", headers=keys.reader).json()["data"]
    ] == [b["id"]]
    assert [
        s["id"] for s in client.get(f"{API}/studies?status=completed", headers=keys.reader).json()["data"]
    ] == [a["id"]]
    own = client.get(f"{API}/studies?owner_key_id={keys.ids['owner']}", headers=keys.reader).json()
    assert {s["id"] for s in own["data"]} == {a["id"], c["id"]}
    p1 = client.get(f"{API}/studies?limit=2", headers=keys.reader).json()
    assert len(p1["data"]) == 2 and p1["next_offset"] == 2
    assert client.get(f"{API}/studies?limit=201", headers=keys.reader).status_code == 422
    assert client.get(f"{API}/studies?status=bogus", headers=keys.reader).status_code == 422


def test_get_404_and_bad_id_422(client: TestClient, keys: Keys) -> None:
    r = client.get(f"{API}/studies/424242", headers=keys.reader)
    assert r.status_code == 404 and r.json()["error"]["code"] == "not_found"
    r = client.get(f"{API}/studies/abc", headers=keys.reader)
    assert r.status_code == 422 and r.json()["error"]["fields"][0]["field"] == "study_id"
    for action in ("pause", "resume", "cancel"):
        assert client.post(f"{API}/studies/424242/{action}", headers=keys.owner).status_code == 404
    assert client.delete(f"{API}/studies/424242", headers=keys.owner).status_code == 404


def test_transitions_and_409(client: TestClient, keys: Keys) -> None:
    sid = _create(client, keys.owner)["id"]
    url = f"{API}/studies/{sid}"
    assert client.post(f"{url}/pause", headers=keys.owner).json()["status"] == "paused"
    assert client.post(f"{url}/pause", headers=keys.owner).json()["status"] == "paused"  # harmless
    assert client.post(f"{url}/resume", headers=keys.owner).json()["status"] == "queued"
    set_status(client.app.state.store, sid, "completed")
    r = client.post(f"{url}/resume", headers=keys.owner)
    assert r.status_code == 409 and r.json()["error"]["code"] == "conflict"
    assert client.post(f"{url}/pause", headers=keys.owner).status_code == 409
    assert client.post(f"{url}/cancel", headers=keys.owner).status_code == 409
    other = _create(client, keys.owner)["id"]
    assert client.post(f"{API}/studies/{other}/cancel", headers=keys.owner).json()["status"] == "cancelled"
    assert client.post(f"{API}/studies/{other}/resume", headers=keys.owner).status_code == 409


def test_delete_owner_only_not_while_running(client: TestClient, keys: Keys) -> None:
    store = client.app.state.store
    sid = _create(client, keys.owner)["id"]
    add_trials(store, sid, [5.0, 4.0])
    set_status(store, sid, "running")
    assert client.delete(f"{API}/studies/{sid}", headers=keys.owner).status_code == 409
    assert client.get(f"{API}/studies/{sid}", headers=keys.reader).status_code == 200
    set_status(store, sid, "paused")
    assert client.delete(f"{API}/studies/{sid}", headers=keys.reader).status_code == 403
    assert client.delete(f"{API}/studies/{sid}", headers=keys.owner).status_code == 204
    assert client.get(f"{API}/studies/{sid}", headers=keys.reader).status_code == 404
    assert client.get(f"{API}/studies/{sid}/trials", headers=keys.reader).status_code == 404


def test_progress_and_convergence_match_stored_trials(client: TestClient, keys: Keys) -> None:
    store = client.app.state.store
    sid = _create(client, keys.owner)["id"]
    costs = [9.0, 7.0, 8.0, 3.0, None, 5.0, 2.5, 4.0]
    statuses = ["complete", "complete", "complete", "complete", "pending", "failed", "complete", "complete"]
    add_trials(store, sid, costs, statuses=statuses, status="running")
    s = client.get(f"{API}/studies/{sid}", headers=keys.reader).json()
    p = s["progress"]
    assert p["evaluations_done"] == 7 and p["evaluations_failed"] == 1
    assert p["best_cost"] == 2.5 and p["best_trial_number"] == 6
    assert p["evaluations_per_s"] == pytest.approx(7 / 4.0)
    assert p["eta_seconds"] == pytest.approx((30 - 7) / (7 / 4.0))
    c = client.get(f"{API}/studies/{sid}/convergence", headers=keys.reader).json()
    # Failed trials (penalty cost) never count; x is the evaluation index (number + 1).
    assert [(q["x"], q["best_cost"]) for q in c["points"]] == [
        (1, 9.0),
        (2, 7.0),
        (4, 3.0),
        (7, 2.5),
        (8, 2.5),
    ]
    w = client.get(f"{API}/studies/{sid}/convergence?x=wall_time&points=2", headers=keys.reader).json()
    assert w["x_unit"] == "s" and len(w["points"]) <= 2 and w["points"][-1]["best_cost"] == 2.5
    assert client.get(f"{API}/studies/{sid}/convergence?x=cost", headers=keys.reader).status_code == 422
    assert client.get(f"{API}/studies/999/convergence", headers=keys.reader).status_code == 404


def test_best_without_trials_is_409(client: TestClient, keys: Keys) -> None:
    sid = _create(client, keys.owner)["id"]
    assert client.get(f"{API}/studies/{sid}/best", headers=keys.reader).status_code == 409
    assert client.get(f"{API}/studies/999/best", headers=keys.reader).status_code == 404


def test_events_stream_progress_best_and_end(client: TestClient, keys: Keys) -> None:
    from api import sse

    store = client.app.state.store
    sid = _create(client, keys.owner)["id"]
    add_trials(store, sid, [4.0, 2.0], status="completed")
    with store.transaction(write=True) as s:  # one of the two was an evaluation-cache hit
        s.execute(update(Study).where(Study.id == sid).values(n_cached=1))
    with client.stream("GET", f"{API}/studies/{sid}/events", headers=keys.reader) as r:
        assert r.status_code == 200 and r.headers["content-type"].startswith("text/event-stream")
        text = "".join(r.iter_text())
    events = sse.parse(text)
    names = [e["event"] for e in events]
    assert names == ["best", "progress", "end"]
    assert events[0]["data"]["cost"] == 2.0 and events[0]["data"]["trial_number"] == 1
    assert events[-1]["data"]["status"] == "completed" and events[-1]["data"]["evaluations_done"] == 2
    assert events[-1]["data"]["simulations"] == 1
    assert client.get(f"{API}/studies/999/events", headers=keys.reader).status_code == 404
    assert client.get(f"{API}/studies/{sid}/events").status_code == 401


def test_unfinished_studies_per_key_are_capped(settings, store, keys: Keys) -> None:
    from api.app import create_app

    app = create_app(settings.model_copy(update={"api_max_concurrent_studies_per_key": 2}), store)
    with TestClient(app) as c:
        ids = [_create(c, keys.owner)["id"] for _ in range(2)]
        r = c.post(f"{API}/studies", json=MINIMAL_SPEC, headers=keys.owner)
        assert r.status_code == 429 and r.json()["error"]["code"] == "too_many_requests"
        assert r.headers["retry-after"] == str(settings.api_retry_after_s)
        assert c.post(f"{API}/studies", json=MINIMAL_SPEC, headers=keys.other).status_code == 201
        c.post(f"{API}/studies/{ids[0]}/cancel", headers=keys.owner)
        assert c.post(f"{API}/studies", json=MINIMAL_SPEC, headers=keys.owner).status_code == 201


def test_best_against_the_stored_manual_baseline_when_no_warm_start(client: TestClient, keys: Keys) -> None:
    import numpy as np

    from sim.engine import evaluate
    from sim.gains import named_gains
    from sim.params import Scenario

    sid = _create(client, keys.owner, warm_start=None)["id"]
    store = client.app.state.store
    add_trials(store, sid, [300.0, 150.0, 200.0], status="completed")
    store_baseline(store, sid, seed=4)
    b = client.get(f"{API}/studies/{sid}/best", headers=keys.reader).json()
    assert b["baseline"] == "manual" and b["trial_number"] == 1 and b["cost"] == 150.0
    assert b["baseline_status"] == "evaluated" and b["baseline_note"] is None and b["baseline_seed"] == 4
    direct = evaluate(np.asarray([named_gains("manual")]), Scenario.default(), np.asarray([4]))[0]
    assert b["baseline_cost"] == direct.cost
    assert list(b["baseline_gains"].values()) == [float(g) for g in named_gains("manual")]
    total = next(t for t in b["terms"] if t["term"] == "total")
    assert total["change_pct"] == pytest.approx(100 * (150.0 - direct.cost) / direct.cost)
    power = next(t for t in b["terms"] if t["term"] == "power")
    assert power["baseline"] == direct.terms["power"]
    time_ = next(t for t in b["metrics"] if t["term"] == "mission_time_s")
    assert time_["baseline"] == direct.metrics["mission_time_s"]


def test_best_says_so_while_the_baseline_is_not_evaluated(client: TestClient, keys: Keys) -> None:
    sid = _create(client, keys.owner)["id"]
    add_trials(client.app.state.store, sid, [300.0, 150.0], status="running")
    b = client.get(f"{API}/studies/{sid}/best", headers=keys.reader).json()
    assert b["cost"] == 150.0 and b["baseline_status"] == "not_evaluated"
    assert b["baseline_note"] == "baseline not evaluated yet"
    assert b["baseline"] is None and b["baseline_gains"] is None and b["baseline_cost"] is None
    assert all(t["baseline"] is None and t["change_pct"] is None for t in b["terms"] + b["metrics"])
    assert next(t for t in b["terms"] if t["term"] == "total")["best"] == 150.0


def test_best_reports_a_failed_baseline(client: TestClient, keys: Keys) -> None:
    sid = _create(client, keys.owner)["id"]
    store = client.app.state.store
    add_trials(store, sid, [300.0], status="running")
    store_baseline(store, sid, error="worker lost twice")
    b = client.get(f"{API}/studies/{sid}/best", headers=keys.reader).json()
    assert b["baseline_status"] == "failed" and b["baseline"] == "warm_start" and b["baseline_seed"] == 0
    assert b["baseline_cost"] is None and "worker lost twice" in b["baseline_note"]
    assert b["baseline_gains"]["kp_att"] == 20.0


def test_ziegler_nichols_warm_start_uses_the_stored_controller(
    client: TestClient, keys: Keys, monkeypatch: pytest.MonkeyPatch
) -> None:
    import services.baseline.ziegler_nichols as zn
    from services.catalog import save_ziegler_nichols
    from services.store import queries

    def refuse(*args, **kwargs):  # type: ignore[no-untyped-def]
        raise AssertionError("POST /studies ran the Ziegler-Nichols procedure although it is stored")

    monkeypatch.setattr(zn, "ziegler_nichols", refuse)
    store = client.app.state.store
    gains = [0.6 + 0.01 * i for i in range(15)]
    with store.transaction(write=True) as s:
        save_ziegler_nichols(s, gains)
    sid = _create(client, keys.owner, warm_start="ziegler-nichols")["id"]
    with store.transaction() as s:
        assert queries.get_study(s, sid).warm_start_gains == gains
    listed = client.get(f"{API}/controllers?source=ziegler-nichols", headers=keys.reader).json()
    assert [c["name"] for c in listed["data"]] == ["ziegler-nichols"]


def test_warm_start_from_a_studys_best_in_every_form_the_cli_takes(client: TestClient, keys: Keys) -> None:
    from services.store import queries

    store = client.app.state.store
    src = _create(client, keys.owner, name="source")["id"]
    add_trials(store, src, [5.0, 2.0, 9.0])
    with store.transaction() as s:
        best = list(queries.best_trial(s, src).gains)
        assert best != list(queries.get_study(s, src).warm_start_gains)
    cgains = [0.5 + 0.1 * i for i in range(15)]
    ctrl = client.post(f"{API}/controllers", json={"name": "mine", "gains": cgains}, headers=keys.owner)
    assert ctrl.status_code == 201, ctrl.text
    cid = ctrl.json()["id"]
    for warm, stored, gains in [
        ({"study": src}, {"study": src}, best),
        (f"study:{src}", {"study": src}, best),
        (f"controller:{cid}", {"controller": cid}, cgains),
        ("controller:mine", {"controller": "mine"}, cgains),
    ]:
        body = _create(client, keys.owner, name="warm", warm_start=warm)
        assert body["spec"]["warm_start"] == stored
        with store.transaction() as s:
            assert queries.get_study(s, body["id"]).warm_start_gains == pytest.approx(gains, rel=0, abs=0)


@pytest.mark.parametrize(
    ("warm", "message"),
    [
        ({"study": 999}, "no study 999"),
        ("study:999", "no study 999"),
        ("study:abc", "study:ID needs a study id"),
        ({"study": 0}, ""),
        ("controller:", "controller: needs an id or a name"),
        ("controller:nope", "no controller"),
    ],
)
def test_a_warm_start_reference_to_nothing_is_422_naming_the_field(
    client: TestClient, keys: Keys, warm: object, message: str
) -> None:
    before = _count(client, keys)
    r = client.post(f"{API}/studies", json={**MINIMAL_SPEC, "warm_start": warm}, headers=keys.owner)
    assert r.status_code == 422, r.text
    fields = r.json()["error"]["fields"]
    assert any(f["field"].startswith("warm_start") and message in f["reason"] for f in fields), fields
    assert _count(client, keys) == before


def test_a_warm_start_from_a_study_without_trials_is_422(client: TestClient, keys: Keys) -> None:
    src = _create(client, keys.owner, name="empty")["id"]
    r = client.post(f"{API}/studies", json={**MINIMAL_SPEC, "warm_start": {"study": src}}, headers=keys.owner)
    assert r.status_code == 422, r.text
    [field] = r.json()["error"]["fields"]
    assert field["field"] == "warm_start.study" and "has no completed trial yet (queued)" in field["reason"]
