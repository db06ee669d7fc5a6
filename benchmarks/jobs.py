"""Controller evaluations as scheduler jobs: what a flight costs to store, serve and dispatch (issue 11).

On a fresh SQLite database, one evaluation of the manual gains on `unseen_test` (turbulence on,
seed 0) is flown through `services.jobs.FlightDispatcher` on the in-process executor (the real
`flight` payload: simulate_trace + ground noise map). Then:

- `stored_bytes`: the stored trace and noise map (JSON with zlib-compressed arrays), beside
  the raw array bytes and what a second zlib pass over the whole payload would give;
- `serve_ms`: p50/p95 of `GET /evaluations/{id}/trace?points=1000` and `/noise-map`, read from
  the database through the real app (TestClient), against `recompute_ms`: simulate_trace +
  ground_noise_map on a warm process, what the request thread paid on a cache miss before;
- `idle_dispatch_ms`: one look for queued flights when there are none (a database round trip),
  and `idle_dispatch_ms_per_s`: what the scheduler's four `dispatch()` calls a second cost
  while idle, with the dispatcher's default `look_every_s` (one look a second), on SQLite and,
  if it runs, PostgreSQL.

Writes `benchmarks/results/jobs.json`. Run: `.venv/bin/python benchmarks/jobs.py [--reps 20]`
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
import zlib
from pathlib import Path

# This file is `benchmarks/jobs.py`: drop its folder from the path so `import api` finds the package.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results" / "jobs.json"


def _pct(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q))


def _idle_dispatch_ms(url: str, reps: int) -> tuple[float, float]:
    """(ms per look, ms per second of 4 dispatch calls with one look a second), nothing queued."""
    from services.executors.inprocess import InProcessExecutor
    from services.jobs import FlightDispatcher
    from services.store.testing import migrated_store

    store = migrated_store(url)
    clock = [0.0]
    try:
        ex = InProcessExecutor()
        looks = FlightDispatcher(store, sweep_every_s=1e9, look_every_s=0.0)
        looks.dispatch(ex)  # warm the connection pool
        t0 = time.perf_counter()
        for _ in range(reps):
            looks.dispatch(ex)
        per_look = 1000.0 * (time.perf_counter() - t0) / reps
        paced = FlightDispatcher(store, sweep_every_s=1e9, clock=lambda: clock[0])
        t0 = time.perf_counter()
        for _ in range(reps):
            paced.dispatch(ex)
            clock[0] += 0.25  # the scheduler's pace
        per_second = 1000.0 * (time.perf_counter() - t0) / (reps * 0.25)
        return per_look, per_second
    finally:
        store.dispose()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=20)
    args = parser.parse_args()

    from fastapi.testclient import TestClient
    from sqlalchemy import select

    from api.app import create_app
    from api.settings import ApiSettings
    from hushtune.codec import decode_array
    from services.executors.inprocess import InProcessExecutor
    from services.jobs import FlightDispatcher, queries
    from services.keys import create_key
    from services.store.models import Controller, Flight
    from services.store.testing import fresh_postgres_url, migrated_store, postgres_available
    from services.studies.spec import TurbulenceSpec
    from sim.acoustics.noise_map import ground_noise_map
    from sim.engine import simulate_trace
    from sim.gains import named_gains
    from sim.params import Scenario

    tmp = Path(tempfile.mkdtemp(prefix="hushtune-jobs-"))
    url = f"sqlite:///{tmp / 'jobs.db'}"
    store = migrated_store(url)
    gains = [float(g) for g in named_gains("manual")]
    with store.transaction(write=True) as s:
        c = Controller(name="manual", source="manual", gains=gains)
        s.add(c)
        s.flush()
        eid = queries.create_evaluation(
            s, c.id, mission="unseen_test", turbulence=TurbulenceSpec(enabled=True), seeds=[0]
        ).id
    d, ex = FlightDispatcher(store), InProcessExecutor()
    t0 = time.perf_counter()
    while True:
        d.dispatch(ex)
        d.accept(ex.poll(0.0))
        with store.transaction() as s:
            if s.scalar(select(Flight.status).where(Flight.evaluation_id == eid)) == "complete":
                break
    fly_s = time.perf_counter() - t0

    with store.transaction() as s:
        row = s.execute(select(Flight.trace, Flight.noise_map).where(Flight.evaluation_id == eid)).one()
    trace, nmap = row.trace, row.noise_map
    text = json.dumps({"trace": trace, "noise_map": nmap})
    raw = sum(decode_array(v).nbytes for part in (trace, nmap) for v in part.values() if isinstance(v, dict))
    stored = {
        "trace_json": len(json.dumps(trace)),
        "noise_map_json": len(json.dumps(nmap)),
        "raw_arrays": int(raw),
        "zlib_of_whole_payload": len(zlib.compress(text.encode(), 6)),
    }

    key, _ = create_key(store, "bench", "read")
    h = {"Authorization": f"Bearer {key}"}
    serve: dict[str, dict[str, float]] = {}
    with TestClient(create_app(ApiSettings(database_url=url), store)) as client:
        for name, path in (("trace", "trace?points=1000"), ("noise_map", "noise-map")):
            times = []
            for _ in range(args.reps + 1):
                t = time.perf_counter()
                assert client.get(f"/api/v1/evaluations/{eid}/{path}", headers=h).status_code == 200
                times.append(1000.0 * (time.perf_counter() - t))
            serve[name] = {"p50": _pct(times[1:], 50), "p95": _pct(times[1:], 95)}

    scen = Scenario.default(mission="unseen_test", turbulence=True)
    recompute = []
    for _ in range(3):
        t = time.perf_counter()
        ground_noise_map(simulate_trace(np.asarray(gains), scen, 0), scen.noise)
        recompute.append(1000.0 * (time.perf_counter() - t))
    store.dispose()

    idle = {"sqlite": _idle_dispatch_ms(f"sqlite:///{tmp / 'idle.db'}", 200)}
    if postgres_available():
        with fresh_postgres_url("hushtune_bench_jobs") as pg:
            idle["postgresql"] = _idle_dispatch_ms(pg, 200)

    out = {
        "fly_s": fly_s,
        "stored_bytes": stored,
        "serve_ms": serve,
        "recompute_ms": {"min": min(recompute[1:]), "first": recompute[0]},
        "idle_dispatch_ms": {k: v[0] for k, v in idle.items()},
        "idle_dispatch_ms_per_s": {k: v[1] for k, v in idle.items()},
    }
    print(json.dumps(out, indent=2))
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
