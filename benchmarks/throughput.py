"""Throughput of the study service: evaluations/s and orchestration overhead per trial.

Real simulator (training_composite, ~40-50 ms per evaluation), real GWO, real
PostgreSQL + Redis, real Celery worker processes (``hushtune worker
--concurrency 1``), and the local process pool on SQLite for comparison.

Overhead per trial = (wall time of the study - pure simulation time) / trials,
with one worker, where the pure simulation time is the sum of the simulator's
own ``wall_time_s`` over the trials (and the study's baseline flight); it
covers dispatch, broker, ingest, optimizer and database. ``scheduler_cpu_ms_per_trial`` is the scheduler
process's own CPU time per trial, the part of that overhead which load from
other processes on the machine does not inflate (use it for A/B comparisons on
a busy machine). It is measured again on a study that already holds
100,000 stored trials (bulk-inserted with one INSERT ... SELECT).

Scaling: each repetition runs the study on 1 and then 2 workers, then one and
two bare simulator processes (no queue, no database) right after, which gives the
ceiling the machine itself puts on 1 -> 2 scaling at that moment (the two vCPUs of
this machine deliver anywhere from 80 % to 96 % of twice one, minute to minute).
Figures are medians over the repetitions: ``scaling_efficiency`` (2-worker rate over
twice the 1-worker rate), ``pure_sim_scaling_efficiency`` (the ceiling) and
``scaling_efficiency_vs_machine`` (their ratio per repetition: what orchestration
keeps of what the machine allows).

Run: ``.venv/bin/python benchmarks/throughput.py`` (needs PostgreSQL on
127.0.0.1:5432 and Redis on 127.0.0.1:6379). Writes
``benchmarks/results/throughput.json``. Other processes share the 2 cores, so
the figures may be pessimistic under load.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from sqlalchemy import func, select, text

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from services.executors.base import Executor  # noqa: E402
from services.executors.celery_executor import CeleryExecutor  # noqa: E402
from services.executors.local import LocalExecutor  # noqa: E402
from services.store import Store  # noqa: E402
from services.store.models import Study, Trial  # noqa: E402
from services.store.testing import fresh_postgres_url, migrated_store  # noqa: E402
from services.studies.scheduler import Scheduler  # noqa: E402
from services.studies.service import create_study  # noqa: E402
from services.studies.testing import celery_workers  # noqa: E402

REDIS_DB = os.environ.get("BENCH_REDIS_DB", "12")  # another checkout's benchmark may use 12
BROKER = f"redis://127.0.0.1:6379/{REDIS_DB}"
N = int(os.environ.get("BENCH_N", 768))  # evaluations per measured study (12 generations of 64)
BATCH = int(os.environ.get("BENCH_BATCH", 64))  # candidates per generation
CHUNK = int(os.environ.get("BENCH_CHUNK", 8))  # candidates per Celery task / pool task
PREFILL = 100_000
REPS = int(os.environ.get("BENCH_REPS", 3))


def _spec(name: str, n: int) -> dict[str, Any]:
    return {
        "name": name,
        "algorithm": "gwo",
        "settings": {"population": BATCH},
        "mission": "training_composite",
        "warm_start": "manual",
        "budget": {"max_evaluations": n},
        "batch_size": BATCH,
        "seed": 1,
    }


def _run(store: Store, executor: Any, sid: int) -> dict[str, float]:
    sched = Scheduler(store, executor, chunk_size=CHUNK, lease_ttl_s=30, batch_deadline_s=300)
    with store.transaction() as s:
        first = s.get(Study, sid).next_number  # type: ignore[union-attr]  # skip prefilled trials
    t0, cpu0 = time.perf_counter(), time.process_time()
    outcome = sched.drive(sid)
    wall, cpu = time.perf_counter() - t0, time.process_time() - cpu0
    assert outcome == "completed", outcome
    with store.transaction() as s:
        q = select(func.count(), func.sum(Trial.eval_wall_time_s)).where(
            Trial.study_id == sid, Trial.number >= first, Trial.status == "complete"
        )
        n, sim = s.execute(q).one()
        baseline = (s.get(Study, sid).baseline or {}).get("evaluation") or {}  # type: ignore[union-attr]
    n, sim = int(n), float(sim or 0.0)
    # The study's baseline is one more flight the simulator makes per study: simulation, not overhead.
    base_sim = float(baseline.get("wall_time_s", 0.0))
    return {
        "n": n,
        "wall_s": wall,
        "sim_s": sim,
        "baseline_sim_s": base_sim,
        "evals_per_s": n / wall,
        "overhead_ms_per_trial": (wall - sim - base_sim) / n * 1e3,
        # The scheduler's own CPU (dispatch, polling, ingest, optimizer, database client): the
        # part of the overhead that CPU contention from other processes does not inflate.
        "scheduler_cpu_ms_per_trial": cpu / n * 1e3,
    }


def _prefill(store: Store, sid: int, n: int) -> None:
    """Bulk-insert ``n`` complete trials into study ``sid`` (server-side, one statement)."""
    gains = json.dumps([0.5] * 15)
    with store.engine.begin() as conn:
        conn.execute(
            text(
                "INSERT INTO trials (study_id, number, generation, gains, seed, status, attempts, failures, "
                "cost, mission_time, final_distance, attitude_oscillation, thrust_oscillation, completion, "
                "overshoot, power, noise, no_movement, created_at, completed_at, elapsed_s) "
                "SELECT :sid, g, 0, CAST(:gains AS JSON), g, 'complete', 1, 0, 200 + random() * 100, "
                "80, 1, 50, 1, 0, 40, 14, 13, 0, now(), now(), g * 0.01 FROM generate_series(0, :n - 1) g"
            ),
            {"sid": sid, "gains": gains, "n": n},
        )
        conn.execute(
            text(
                "UPDATE studies SET next_number = :n, n_complete = :n, max_evaluations = :total "
                "WHERE id = :sid"
            ),
            {"sid": sid, "n": n, "total": n + N},
        )
        conn.execute(text("ANALYZE trials"))


_PURE = """
import sys, time, numpy as np
from worker.evaluate import pin_threads
pin_threads(1)
from sim.engine import evaluate
from sim.gains import named_gains
from sim.params import Scenario
sc = Scenario.default()
g = np.repeat(named_gains("manual")[None, :], 8, 0)
evaluate(g[:1], sc, np.zeros(1, dtype=np.int64))
t = time.perf_counter(); n = 0
while time.perf_counter() - t < float(sys.argv[1]):
    evaluate(g, sc, np.arange(8)); n += 8
print(n / (time.perf_counter() - t))
"""


def _pure_sim_rate(processes: int, seconds: float = 5.0) -> float:
    """Evaluations/s of ``processes`` bare simulator processes (no queue, no database)."""
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", _PURE, str(seconds)], cwd=ROOT, stdout=subprocess.PIPE, text=True
        )
        for _ in range(processes)
    ]
    return sum(float(p.communicate()[0].strip().splitlines()[-1]) for p in procs)


def _warm(executor: Executor, store: Store, n_workers: int) -> None:
    """Load the simulator (numba cache, rotor table) in every worker before measuring."""
    n = max(4 * CHUNK * n_workers, BATCH)  # at least one population: the spec refuses a smaller budget
    with store.transaction(write=True) as s:
        sid = create_study(s, {**_spec("warm-up", n), "batch_size": 4 * CHUNK * n_workers}).id
    Scheduler(store, executor, chunk_size=CHUNK).drive(sid)


def main() -> int:
    results: dict[str, Any] = {
        "executor": "celery",
        "broker": "redis",
        "database": "postgresql",
        "evaluations_per_study": N,
        "batch_size": BATCH,
        "chunk_size": CHUNK,
        "mission": "training_composite",
        "algorithm": "gwo",
    }
    subprocess.run(["redis-cli", "-n", REDIS_DB, "flushdb"], capture_output=True, check=True)
    with fresh_postgres_url("hushtune_bench") as url, tempfile.TemporaryDirectory() as tmp:
        store = migrated_store(url)
        runs: dict[str, dict[str, float]] = {}
        reps: list[dict[str, float]] = []
        for rep in range(REPS):
            rates: dict[int, dict[str, float]] = {}
            for workers in (1, 2):
                with celery_workers(BROKER, workers, log_dir=Path(tmp), env=None):
                    ex = CeleryExecutor(BROKER, chunk_size=CHUNK, parallelism=workers)
                    _warm(ex, store, workers)
                    with store.transaction(write=True) as s:
                        sid = create_study(s, _spec(f"celery-{workers}w-{rep}", N)).id
                    rates[workers] = _run(store, ex, sid)
                    if workers == 1 and rep == 0:
                        with store.transaction(write=True) as s:
                            big = create_study(s, _spec("celery-1w-100k", N)).id
                        _prefill(store, big, PREFILL)
                        runs["celery_1w_100k"] = _run(store, ex, big)
                        with store.transaction() as s:
                            stored = s.scalar(select(func.count()).select_from(Trial))
                        results["trials_stored_at_100k_run"] = int(stored or 0)
                    ex.close()
            # The machine's own ceiling right now: two bare simulator processes, no orchestration.
            pure1, pure2 = _pure_sim_rate(1), _pure_sim_rate(2)
            one, two = rates[1], rates[2]
            eff = two["evals_per_s"] / (2 * one["evals_per_s"])
            ceiling = pure2 / (2 * pure1)
            reps.append(
                {
                    "evals_per_s_1_worker": one["evals_per_s"],
                    "evals_per_s_2_workers": two["evals_per_s"],
                    "overhead_ms_per_trial": one["overhead_ms_per_trial"],
                    "scheduler_cpu_ms_per_trial": one["scheduler_cpu_ms_per_trial"],
                    "scaling_efficiency": eff,
                    "pure_sim_scaling_efficiency": ceiling,
                    "scaling_efficiency_vs_machine": eff / ceiling,
                    # Under CPU contention each evaluation gets slower with 2 workers; this
                    # divides that out, leaving the part of the loss due to orchestration.
                    "scaling_efficiency_sim_normalized": eff
                    * (two["sim_s"] / two["n"])
                    / (one["sim_s"] / one["n"]),
                    "pure_sim_evals_per_s_1_process": pure1,
                    "pure_sim_evals_per_s_2_processes": pure2,
                    "sim_ms_per_evaluation": one["sim_s"] / one["n"] * 1e3,
                }
            )
            for workers, run in rates.items():
                runs[f"celery_{workers}w_rep{rep}"] = run
            print(f"rep {rep}: " + ", ".join(f"{k} {v:.3f}" for k, v in reps[-1].items()), flush=True)
        store.dispose()

        local_store = migrated_store(f"sqlite:///{Path(tmp) / 'local.db'}")
        with LocalExecutor(workers=1, chunk_size=CHUNK) as lex:
            _warm(lex, local_store, 1)
            with local_store.transaction(write=True) as s:
                sid = create_study(s, _spec("local-1w", N)).id
            runs["local_1w"] = _run(local_store, lex, sid)
        local_store.dispose()

    for key in reps[0]:
        results[key] = round(statistics.median(r[key] for r in reps), 3)
    for key in ("scaling_efficiency", "pure_sim_scaling_efficiency"):
        results[f"{key}_per_rep"] = [round(r[key], 3) for r in reps]
    results.update(
        {
            "repetitions": REPS,
            "overhead_ms_per_trial_at_100k": round(runs["celery_1w_100k"]["overhead_ms_per_trial"], 3),
            "evals_per_s_local_executor": round(runs["local_1w"]["evals_per_s"], 2),
            "overhead_ms_per_trial_local_executor": round(runs["local_1w"]["overhead_ms_per_trial"], 3),
            "runs": {k: {kk: round(vv, 4) for kk, vv in v.items()} for k, v in runs.items()},
        }
    )
    out = ROOT / "benchmarks" / "results"
    out.mkdir(parents=True, exist_ok=True)
    (out / "throughput.json").write_text(json.dumps(results, indent=2) + "\n")
    print(
        f"{'run':<18}{'trials':>8}{'wall s':>9}{'sim s':>9}{'eval/s':>9}{'overhead ms/trial':>19}"
        f"{'sched cpu ms/trial':>20}"
    )
    for name, r in runs.items():
        print(
            f"{name:<18}{r['n']:>8.0f}{r['wall_s']:>9.2f}{r['sim_s']:>9.2f}{r['evals_per_s']:>9.2f}"
            f"{r['overhead_ms_per_trial']:>19.3f}{r['scheduler_cpu_ms_per_trial']:>20.3f}"
        )
    for key in (
        "evals_per_s_1_worker",
        "evals_per_s_2_workers",
        "scaling_efficiency",
        "scaling_efficiency_per_rep",
        "pure_sim_scaling_efficiency",
        "pure_sim_scaling_efficiency_per_rep",
        "scaling_efficiency_vs_machine",
        "scaling_efficiency_sim_normalized",
        "overhead_ms_per_trial",
        "scheduler_cpu_ms_per_trial",
        "overhead_ms_per_trial_at_100k",
        "evals_per_s_local_executor",
        "executor",
        "broker",
        "database",
    ):
        print(f"{key:<36}{results[key]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
