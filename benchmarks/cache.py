"""The evaluation cache: how many evaluations repeat an earlier one, and the wall time saved.

A GA study (paper defaults: 30 individuals, crossover 0.8, mutation 0.1 per gene) on the paper's
test case 2 (``training_composite``, calm, so deterministic; bounded box; manual warm start), on
the embedded path (SQLite + the local pool of 2 processes), run twice per repetition:
with the cache (``Scheduler`` default) and without it (``evaluation_cache=False``), alternating
which goes first. Both runs must give the same trials bit for bit (numbers, gains, costs); the
benchmark checks it. Then the same for GWO with the paper's ``a`` schedule (what ``hushtune
reproduce`` runs), whose last planned generation is one point, and with the default schedule.

Figures (medians over the repetitions; the top-level keys are the GA study):
``evaluations`` (trials, charged to the budget), ``simulations`` (trials actually simulated),
``duplicate_fraction`` (trials whose exact gains an earlier trial of the study had, counted from
the stored gains, not from the cache), ``wall_s_cached`` / ``wall_s_uncached`` (active seconds of
the study: the wall time the scheduler drove it), ``wall_saved_fraction``, and
``sim_s_cached`` / ``sim_s_uncached`` (the simulator's own seconds summed over the trials, which
load from other processes on the shared machine inflates less than the wall time).

Run: ``.venv/bin/python benchmarks/cache.py`` (18 studies of 900 evaluations: about 6 minutes on
an idle 2-core machine, 25 under load; ``BENCH_N``, ``BENCH_REPS`` override the 900 evaluations
and 3 repetitions). Writes
``benchmarks/results/cache.json``.
"""

from __future__ import annotations

import json
import os
import statistics
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from sqlalchemy import select

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from services.executors.local import LocalExecutor  # noqa: E402
from services.store import Store  # noqa: E402
from services.store.models import Study, Trial  # noqa: E402
from services.store.testing import migrated_store  # noqa: E402
from services.studies.scheduler import Scheduler  # noqa: E402
from services.studies.service import create_study  # noqa: E402

N = int(os.environ.get("BENCH_N", 900))
REPS = int(os.environ.get("BENCH_REPS", 3))
WORKLOADS: dict[str, dict[str, Any]] = {
    "ga": {"algorithm": "ga", "settings": {}},
    "gwo_paper_schedule": {"algorithm": "gwo", "settings": {"a_schedule": "paper"}},
    "gwo_default_schedule": {"algorithm": "gwo", "settings": {}},
}


def _spec(name: str, workload: dict[str, Any]) -> dict[str, Any]:
    return {
        "name": name,
        **workload,
        "mission": "training_composite",
        "warm_start": "manual",
        "budget": {"max_evaluations": N},
        "seed": 0,
    }


def _drive(store: Store, pool: LocalExecutor, workload: dict[str, Any], cached: bool) -> dict[str, Any]:
    with store.transaction(write=True) as s:
        sid = create_study(s, _spec(f"{workload['algorithm']}-{cached}", workload)).id
    sent = pool.items_submitted
    assert Scheduler(store, pool, evaluation_cache=cached).drive(sid) == "completed"
    with store.transaction() as s:
        study = s.get(Study, sid)
        assert study is not None
        rows = s.execute(
            select(Trial.number, Trial.gains, Trial.cost).where(Trial.study_id == sid).order_by(Trial.number)
        ).all()
        seen: set[bytes] = set()
        repeats = 0
        for r in rows:
            key = np.asarray(r.gains, dtype=np.float64).tobytes()
            repeats += key in seen
            seen.add(key)
        return {
            "trials": [(r.number, r.gains, r.cost) for r in rows],
            "evaluations": study.n_done,
            "simulations": study.n_simulated,
            "dispatched": pool.items_submitted - sent,
            "duplicate_fraction": repeats / len(rows),
            "wall_s": float(study.active_seconds),
            "sim_s": float(study.sim_seconds),
        }


def _measure(store: Store, pool: LocalExecutor, workload: dict[str, Any]) -> dict[str, Any]:
    walls: dict[bool, list[float]] = {True: [], False: []}
    sims: dict[bool, list[float]] = {True: [], False: []}
    last: dict[bool, dict[str, Any]] = {}
    for rep in range(REPS):
        for cached in ((True, False) if rep % 2 == 0 else (False, True)):
            last[cached] = _drive(store, pool, workload, cached)
            walls[cached].append(last[cached]["wall_s"])
            sims[cached].append(last[cached]["sim_s"])
        if last[True]["trials"] != last[False]["trials"]:
            raise SystemExit(f"{workload}: the cache changed the trials (numbers, gains or costs)")
    on, off = last[True], last[False]
    wall_on, wall_off = statistics.median(walls[True]), statistics.median(walls[False])
    return {
        "evaluations": on["evaluations"],
        "simulations": on["simulations"],
        "simulations_uncached": off["simulations"],
        "dispatched_cached": on["dispatched"],
        "dispatched_uncached": off["dispatched"],
        "duplicate_fraction": round(on["duplicate_fraction"], 4),
        "wall_s_cached": round(wall_on, 3),
        "wall_s_uncached": round(wall_off, 3),
        "wall_saved_fraction": round(1.0 - wall_on / wall_off, 4),
        "sim_s_cached": round(statistics.median(sims[True]), 3),
        "sim_s_uncached": round(statistics.median(sims[False]), 3),
        "wall_s_cached_runs": [round(w, 3) for w in walls[True]],
        "wall_s_uncached_runs": [round(w, 3) for w in walls[False]],
        "identical_trials": True,
    }


def main() -> int:
    out: dict[str, Any] = {"n": N, "reps": REPS, "workers": 2, "mission": "training_composite"}
    with tempfile.TemporaryDirectory(prefix="cache-bench-") as tmp:
        store = migrated_store(f"sqlite:///{Path(tmp) / 'bench.db'}")
        pool = LocalExecutor(workers=2, chunk_size=8)
        try:
            per = {name: _measure(store, pool, w) for name, w in WORKLOADS.items()}
        finally:
            pool.close()
            store.dispose()
    out.update(per["ga"])
    out["workloads"] = per
    for name, r in per.items():
        print(
            f"{name:>22}: {r['evaluations']} evaluations, {r['simulations']} simulated "
            f"({100 * r['duplicate_fraction']:.1f} % repeats); wall {r['wall_s_cached']:.1f} s cached vs "
            f"{r['wall_s_uncached']:.1f} s uncached ({100 * r['wall_saved_fraction']:.1f} % saved); "
            f"simulator {r['sim_s_cached']:.1f} s vs {r['sim_s_uncached']:.1f} s"
        )
    path = ROOT / "benchmarks" / "results" / "cache.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
