"""REST API latency on a large study (issue 7, "Numbers").

On PostgreSQL (127.0.0.1:5432, user postgres) a fresh database gets the real schema, one study and
100,000 trials bulk-inserted with COPY; the API runs under uvicorn on 127.0.0.1 in its own process.
Measured over HTTP with a real key:

- p95 latency of `GET /studies/{id}/convergence`, `GET /studies/{id}` and
  `GET /studies/{id}/trials?limit=100` (sequential requests after a warm-up), and the latency of
  the very first convergence request (`cold_ms_convergence`, before the server's curve cache has
  the study's finished prefix);
- `p95_ms_trial_table`: the dashboard's trial table pages (issue 17): 50 rows with the table's
  fields, sorted by each sortable column both ways, at offsets spread over the whole study (the
  last page included), with and without its filters (aborted flights, a cost range, a reason);
- 200 read requests from 20 concurrent clients (a mix of the three), counting errors.

Targets: convergence and study <= 100 ms p95, trials and trial table <= 50 ms p95, no errors.
Writes `benchmarks/results/api.json`. The machine is shared, so numbers may be pessimistic.

Run: `.venv/bin/python benchmarks/api.py [--trials 100000] [--requests 200]`
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

# This file is `benchmarks/api.py`: drop its folder from the path so `import api` finds the package.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import httpx  # noqa: E402
import numpy as np  # noqa: E402
import psycopg  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results" / "api.json"
ADMIN_URL = "postgresql://postgres@127.0.0.1:5432/test"
DB_NAME = os.environ.get("HUSHTUNE_BENCH_DB", "hushtune_bench_api")
ABORTED_EVERY = 20  # every 20th trial is an aborted flight (abort reason, penalty-sized cost)
TERMS = (
    "mission_time", "final_distance", "attitude_oscillation", "thrust_oscillation",
    "completion", "overshoot", "power", "noise", "no_movement",
)  # fmt: skip


def fresh_database() -> str:
    with psycopg.connect(ADMIN_URL, autocommit=True) as conn:
        conn.execute(f"DROP DATABASE IF EXISTS {DB_NAME} WITH (FORCE)")
        conn.execute(f"CREATE DATABASE {DB_NAME}")
    return f"postgresql://postgres@127.0.0.1:5432/{DB_NAME}"


def populate(url: str, n_trials: int) -> tuple[int, str]:
    """Schema, one key, one completed study with `n_trials` trials; returns (study id, key)."""
    from services.keys import create_key
    from services.store.db import Store, make_engine
    from services.store.migrate import upgrade
    from services.studies.service import create_study

    engine = make_engine(url)
    upgrade(engine)
    engine.dispose()
    store = Store(url)
    key, _ = create_key(store, "bench", "read,write")
    spec = {"name": "bench", "algorithm": "gwo", "budget": {"max_evaluations": n_trials}}
    with store.transaction(write=True) as s:
        study_id = create_study(s, spec).id
    store.dispose()

    rng = np.random.default_rng(0)
    costs = 150.0 + 400.0 * rng.random(n_trials) * np.exp(-np.arange(n_trials) / (n_trials / 8))
    cols = ["study_id", "number", "generation", "gains", "seed", "status", "attempts", "failures", "cost",
            "created_at", "dispatched_at", "completed_at", "elapsed_s", "eval_wall_time_s",
            "mission_time_s", "mean_power_w", "mean_swl_db", "worker", "abort_reason", *TERMS]  # fmt: skip
    t0 = time.time()
    pg = url.replace("postgresql+psycopg://", "postgresql://")
    with psycopg.connect(pg) as conn, conn.cursor() as cur:
        with cur.copy(f"COPY trials ({', '.join(cols)}) FROM STDIN") as copy:
            for i in range(n_trials):
                gains = json.dumps([round(float(g), 6) for g in rng.random(15)])
                aborted = i % ABORTED_EVERY == 7
                c = float(costs[i]) + (5000.0 if aborted else 0.0)
                stamp = "2026-01-01 00:00:00+00"
                terms = [c * (k + 1) / 45.0 for k in range(len(TERMS))]  # sums to c
                copy.write_row(
                    [study_id, i, i // 30, gains, 0, "complete", 1, 0, c, stamp, stamp, stamp,
                     0.5 * (i + 1), 0.4, 60.0, 400.0, 85.0, "bench",
                     "attitude_divergence" if aborted else None, *terms]
                )  # fmt: skip
                costs[i] = c
        best = int(np.argmin(costs))
        cur.execute("SELECT id FROM trials WHERE study_id = %s AND number = %s", (study_id, best))
        best_id = cur.fetchone()[0]
        cur.execute(
            "UPDATE studies SET status='completed', n_complete=%s, next_number=%s, active_seconds=%s, "
            "sim_seconds=%s, best_trial_id=%s, best_cost=%s WHERE id=%s",
            (n_trials, n_trials, 0.5 * n_trials, 0.4 * n_trials, best_id, float(costs[best]), study_id),
        )
        conn.commit()
    with psycopg.connect(pg, autocommit=True) as conn:
        conn.execute("VACUUM ANALYZE trials")
        conn.execute("VACUUM ANALYZE studies")
    print(f"inserted {n_trials} trials in {time.time() - t0:.1f} s")
    return study_id, key


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_server(url: str, port: int) -> subprocess.Popen:
    env = {**os.environ, "HUSHTUNE_DATABASE_URL": url}
    proc = subprocess.Popen(
        [sys.executable, "-m", "uvicorn", "--factory", "api.app:create_app", "--host", "127.0.0.1",
         "--port", str(port), "--log-level", "warning", "--no-access-log"],
        env=env, cwd=ROOT,
    )  # fmt: skip
    deadline = time.time() + 60
    while time.time() < deadline:
        try:
            if httpx.get(f"http://127.0.0.1:{port}/health", timeout=1.0).status_code == 200:
                return proc
        except httpx.HTTPError:
            pass
        time.sleep(0.2)
    proc.kill()
    raise RuntimeError("the API did not start")


def p95(samples: list[float]) -> float:
    s = sorted(samples)
    return s[max(0, math.ceil(0.95 * len(s)) - 1)]


def timed(client: httpx.Client, path: str, n: int) -> tuple[list[float], int]:
    times, errors = [], 0
    for _ in range(n):
        t = time.perf_counter()
        r = client.get(path)
        times.append((time.perf_counter() - t) * 1000.0)
        errors += r.status_code != 200
    return times, errors


TABLE_FIELDS = "number,status,cost,terms,abort_reason,error,elapsed_s,evaluation_s"
TABLE_SORTS = ("number", "status", "cost", *TERMS, "elapsed_s", "abort_reason")
TABLE_FILTERS = ("", "&aborted=true", "&status=complete&aborted=false", "&cost_min=200&cost_max=400",
                 "&reason=attitude")  # fmt: skip


def table_paths(study_id: int, n_trials: int, n: int) -> list[str]:
    """`n` trial table pages: every sort both ways, offsets over the whole study, every filter."""
    rng = random.Random(17)
    out = []
    for k in range(n):
        sort = ("-" if k % 2 else "") + TABLE_SORTS[(k // 2) % len(TABLE_SORTS)]
        offset = n_trials - 50 if k % 10 == 9 else 50 * rng.randrange(n_trials // 50)
        filt = TABLE_FILTERS[k % len(TABLE_FILTERS)]
        if filt:
            offset = 50 * rng.randrange(4)  # filtered tables are short: their first pages
        out.append(f"/studies/{study_id}/trials?fields={TABLE_FIELDS}&limit=50&sort={sort}&offset={offset}{filt}")
    return out


def timed_each(client: httpx.Client, paths: list[str]) -> tuple[list[float], int]:
    times, errors = [], 0
    for path in paths:
        t = time.perf_counter()
        r = client.get(path)
        times.append((time.perf_counter() - t) * 1000.0)
        errors += r.status_code != 200
    return times, errors


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=100_000)
    ap.add_argument("--requests", type=int, default=200, help="sequential requests per endpoint")
    ap.add_argument("--clients", type=int, default=20)
    ap.add_argument("--concurrent", type=int, default=200)
    args = ap.parse_args()

    url = fresh_database()
    study_id, key = populate(url, args.trials)
    port = free_port()
    proc = start_server(url, port)
    base = f"http://127.0.0.1:{port}/api/v1"
    headers = {"Authorization": f"Bearer {key}"}
    paths = {
        "convergence": f"/studies/{study_id}/convergence",
        "study": f"/studies/{study_id}",
        "trials": f"/studies/{study_id}/trials?limit=100",
    }
    results: dict[str, float | int | str] = {}
    errors = 0
    try:
        with httpx.Client(base_url=base, headers=headers, timeout=30.0) as client:
            # The first convergence request scans the study once (window query); later ones read
            # only trials past the finished prefix (see services/studies/convergence.py). Report both.
            cold, _ = timed(client, paths["convergence"], 1)
            results["cold_ms_convergence"] = round(cold[0], 2)
            for path in paths.values():  # warm-up: connections, plans, caches
                timed(client, path, 10)
            for name, path in paths.items():
                times, errs = timed(client, path, args.requests)
                errors += errs
                results[f"p95_ms_{name}"] = round(p95(times), 2)
                results[f"median_ms_{name}"] = round(float(np.median(times)), 2)
            timed_each(client, table_paths(study_id, args.trials, 40))  # warm-up: plans of every sort
            times, errs = timed_each(client, table_paths(study_id, args.trials, args.requests))
            errors += errs
            results["p95_ms_trial_table"] = round(p95(times), 2)
            results["median_ms_trial_table"] = round(float(np.median(times)), 2)
        # Concurrent reads: `clients` threads share `concurrent` requests over the three endpoints.
        todo = [random.Random(i).choice(list(paths.values())) for i in range(args.concurrent)]
        lock = threading.Lock()
        conc_times: list[float] = []
        conc_errors = [0]

        def worker() -> None:
            with httpx.Client(base_url=base, headers=headers, timeout=60.0) as c:
                while True:
                    with lock:
                        if not todo:
                            return
                        path = todo.pop()
                    t = time.perf_counter()
                    try:
                        ok = c.get(path).status_code == 200
                    except httpx.HTTPError:
                        ok = False
                    with lock:
                        conc_times.append((time.perf_counter() - t) * 1000.0)
                        conc_errors[0] += not ok

        t0 = time.perf_counter()
        threads = [threading.Thread(target=worker) for _ in range(args.clients)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        wall = time.perf_counter() - t0
        results["concurrent_requests"] = len(conc_times)
        results["concurrent_clients"] = args.clients
        results["concurrent_p95_ms"] = round(p95(conc_times), 2)
        results["concurrent_wall_s"] = round(wall, 3)
        results["errors"] = errors + conc_errors[0]
    finally:
        proc.terminate()
        proc.wait(timeout=20)
    results["trials_stored"] = args.trials
    results["database"] = "postgresql"
    results["targets"] = "convergence,study <= 100 ms p95; trials, trial_table <= 50 ms p95; 0 errors"
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(results, indent=2) + "\n")
    width = max(len(k) for k in results)
    for k, v in results.items():
        print(f"{k:<{width}}  {v}")
    ok = (
        results["p95_ms_convergence"] <= 100
        and results["p95_ms_study"] <= 100
        and results["p95_ms_trials"] <= 50
        and results["p95_ms_trial_table"] <= 50
        and results["errors"] == 0
    )
    print("targets met" if ok else "TARGETS MISSED")
    return 0


if __name__ == "__main__":
    sys.exit(main())
