"""The end-to-end flow over HTTP, shared by the SQLite and PostgreSQL tests.

Submit a GWO study warm-started from the manual gains, watch its progress (polling and the event
stream), pause it, check it stops, resume it, let it finish, read its best trial and convergence,
and evaluate its best controller on `unseen_test`. Independent truths: the budget is met exactly
with no trial lost or doubled, the convergence curve is the running minimum of the stored costs,
the best is the minimum, and the evaluation through the API equals a direct call of
`sim.engine.evaluate` with the same gains, scenario and seed (the simulator is deterministic).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import httpx
import numpy as np

from services.executors.local import LocalExecutor
from services.jobs import FlightDispatcher
from services.store.db import Store
from services.studies.scheduler import Scheduler

API = "/api/v1"
BUDGET = 16
SPEC = {
    "name": "flow",
    "algorithm": "gwo",
    "settings": {"population": 4},
    "mission": "training_composite",
    "warm_start": "manual",
    "budget": {"max_evaluations": BUDGET},
    "seed": 7,
}


@contextmanager
def running_scheduler(store: Store) -> Iterator[tuple[Scheduler, FlightDispatcher]]:
    """A real scheduler (studies and flights, as in `hushtune serve`) on a real local pool, in a thread."""
    executor = LocalExecutor(workers=1, chunk_size=2)
    flights = FlightDispatcher(store, deadline_s=120.0, heartbeat_ttl_s=10.0)
    scheduler = Scheduler(
        store, executor, lease_ttl_s=10.0, batch_deadline_s=120.0, poll_interval_s=0.2, sources=[flights]
    )
    thread = threading.Thread(target=scheduler.run, daemon=True)
    thread.start()
    try:
        yield scheduler, flights
    finally:
        scheduler.stop()
        thread.join(timeout=60)
        executor.close()


def wait_for(fn: Any, timeout: float = 180.0, step: float = 0.2) -> Any:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        value = fn()
        if value:
            return value
        time.sleep(step)
    raise AssertionError("timed out waiting")


def run_flow(http: httpx.Client, store: Store, owner: dict[str, str], reader: dict[str, str]) -> None:
    from sim.engine import evaluate
    from sim.params import Scenario

    r = http.post(f"{API}/studies", json=SPEC, headers=owner)
    assert r.status_code == 201, r.text
    study = r.json()
    url = study["links"]["self"]

    def progress() -> dict:
        return http.get(url, headers=reader).json()

    with running_scheduler(store):
        wait_for(lambda: progress()["progress"]["evaluations_done"] >= 4)
        s = progress()
        assert s["status"] == "running" and s["progress"]["evaluations_per_s"] > 0
        # Pause: the scheduler lets go, and no more evaluations are charged.
        assert http.post(f"{url}/pause", headers=owner).json()["status"] == "paused"
        wait_for(lambda: http.get(url, headers=reader).json()["status"] == "paused")
        time.sleep(1.0)
        done_paused = progress()["progress"]["evaluations_done"]
        time.sleep(1.5)
        assert progress()["progress"]["evaluations_done"] == done_paused < BUDGET
        assert http.post(f"{url}/resume", headers=owner).json()["status"] in ("queued", "running")
        # Follow the event stream to the end.
        with http.stream("GET", f"{url}/events", headers=reader, timeout=180.0) as stream:
            text = "".join(stream.iter_text())
        final = wait_for(lambda: (p := progress())["status"] == "completed" and p)
    from api import sse

    events = sse.parse(text)
    assert events[-1]["event"] == "end" and events[-1]["data"]["status"] == "completed"
    assert any(e["event"] == "best" for e in events)
    assert final["progress"]["evaluations_done"] == BUDGET
    assert http.post(f"{url}/resume", headers=owner).status_code == 409

    trials = http.get(f"{url}/trials?limit=1000&fields=number,status,cost,gains", headers=reader).json()
    assert trials["count"] == BUDGET
    numbers = [t["number"] for t in trials["data"]]
    assert numbers == list(range(BUDGET))  # none lost, none doubled
    costs = [t["cost"] for t in trials["data"] if t["status"] == "complete"]
    assert all(math.isfinite(c) for c in costs)

    best = http.get(f"{url}/best", headers=reader).json()
    assert best["cost"] == min(costs) == final["progress"]["best_cost"]
    total = next(t for t in best["terms"] if t["term"] == "total")
    assert total["best"] == best["cost"]
    assert best["baseline_status"] == "evaluated"
    assert best["baseline"] == "warm_start" and best["baseline_gains"]["kp_att"] == 20.0
    assert total["baseline"] == best["baseline_cost"] > 0
    assert math.isclose(total["change_pct"], 100 * (best["cost"] - total["baseline"]) / total["baseline"])
    assert math.isclose(
        sum(t["best"] for t in best["terms"] if t["term"] != "total"), best["cost"], rel_tol=1e-9
    )

    conv = http.get(f"{url}/convergence", headers=reader).json()
    running_min, want = math.inf, []
    for t in trials["data"]:
        if t["status"] == "complete" and t["cost"] < running_min:
            running_min = t["cost"]
            want.append((t["number"] + 1.0, t["cost"]))
    assert [(p["x"], p["best_cost"]) for p in conv["points"]][: len(want)] == want
    assert conv["points"][-1] == {
        "x": float(BUDGET),
        "best_cost": best["cost"],
        "trial_number": best["trial_number"],
    }
    wall = http.get(f"{url}/convergence?x=wall_time", headers=reader).json()
    assert wall["points"][-1]["best_cost"] == best["cost"]

    # The best controller was stored; fly it on the unseen mission.
    controllers = http.get(f"{API}/controllers?source=study", headers=reader).json()["data"]
    ctrl = next(c for c in controllers if c["study_id"] == study["id"])
    assert ctrl["cost"] == best["cost"] and ctrl["gains"] == best["gains"]
    r = http.post(
        f"{API}/controllers/{ctrl['id']}/evaluations",
        json={"mission": "unseen_test", "seeds": [3]},
        headers=owner,
    )
    assert r.status_code == 202, r.text
    ev_url = r.json()["links"]["self"]
    with running_scheduler(store):  # the scheduler flies evaluations too
        ev = wait_for(
            lambda: (e := http.get(ev_url, headers=reader).json())["status"] in ("complete", "failed") and e
        )
    assert ev["status"] == "complete", ev["error"]
    direct = evaluate(
        np.asarray([list(best["gains"].values())]), Scenario.default(mission="unseen_test"), np.asarray([3])
    )[0]
    assert math.isclose(ev["cost"], direct.cost, rel_tol=1e-12)
    assert math.isclose(ev["indicators"]["mean_power_w"], direct.metrics["mean_power_w"], rel_tol=1e-12)
    assert math.isclose(ev["indicators"]["mission_time_s"], direct.metrics["mission_time_s"], rel_tol=1e-12)
    assert (
        ev["indicators"]["mean_spl_receivers_db"] is not None
        and 0 < ev["indicators"]["mean_spl_receivers_db"] < 120
    )
    assert math.isclose(sum(v for v in ev["terms"].values() if v is not None), ev["cost"], rel_tol=1e-9)

    tr = http.get(f"{ev_url}/trace?points=500", headers=reader).json()
    assert 2 <= tr["points"] <= 501 and len(tr["position"]) == tr["points"] == len(tr["t"])
    assert tr["t"] == sorted(tr["t"]) and tr["t"][0] == 0.0
    assert math.isclose(tr["t"][-1], direct.metrics["mission_time_s"], abs_tol=0.05)
    nm = http.get(f"{ev_url}/noise-map", headers=reader).json()
    assert len(nm["spl_avg_db"]) == len(nm["y"]) and len(nm["spl_avg_db"][0]) == len(nm["x"])
    assert math.isclose(nm["mean_spl_receivers_db"], ev["indicators"]["mean_spl_receivers_db"], rel_tol=1e-9)
