"""Start-up (issue 17): a warm ``hushtune tune --max-evals 40`` end to end, and the cold compile.

The warm figure is the wall time of the whole command (``python -m services.cli tune
--max-evals 40 --json``: default algorithm, mission and pool, a fresh SQLite file each run,
the simulator's numba cache warm), the median of ``--reps`` runs. Its evaluating part is read
from the database: from the first trial's dispatch to the last trial's completion. The study's
``active_seconds`` (what the study reports as its own time) is given beside it.

With ``--cold``, ``python -m sim.compile`` is timed with ``NUMBA_CACHE_DIR`` pointed at an empty
directory: the compile ``make setup`` does once (about a minute).

Figures (``benchmarks/results/startup.json``): ``warm_tune_40_s``, ``evaluating_s``,
``active_s`` (medians), ``runs`` (every run), ``cold_compile_s`` (null unless ``--cold``).

Run: ``.venv/bin/python benchmarks/startup.py [--reps 3] [--cold] [--repo DIR]`` (``--repo``: time
another checkout of hushtune, e.g. to compare before and after a change; its cache is warmed first).
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import sqlite3
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results" / "startup.json"


def _env(repo: Path, **extra: str) -> dict[str, str]:
    env = dict(os.environ)
    env.pop("HUSHTUNE_DATABASE_URL", None)
    env.update({"PYTHONPATH": str(repo), "PYTHONUNBUFFERED": "1", **extra})
    return env


def _evaluating_s(db: Path) -> float:
    """First dispatch to last completion of the study's trials [s] (UTC timestamps in the file)."""
    with sqlite3.connect(db) as con:
        first, last = con.execute("select min(dispatched_at), max(completed_at) from trials").fetchone()
    return (dt.datetime.fromisoformat(last) - dt.datetime.fromisoformat(first)).total_seconds()


def warm_tune(repo: Path, tmp: Path, run: int) -> dict[str, float]:
    """One ``tune --max-evals 40`` on a fresh SQLite file: wall, evaluating and active seconds."""
    db = tmp / f"tune-{run}.db"
    start = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-m", "services.cli", "tune", "--max-evals", "40", "--db", f"sqlite:///{db}",
         "--json"],
        cwd=repo, env=_env(repo), capture_output=True, text=True, check=True,
    )
    wall = time.perf_counter() - start
    result = json.loads(out.stdout)
    assert result["status"] == "completed" and result["evaluations"] == 40, result
    return {"wall_s": round(wall, 3), "evaluating_s": round(_evaluating_s(db), 3),
            "active_s": round(float(result["active_seconds"]), 3)}


def cold_compile(repo: Path, tmp: Path) -> float:
    """``python -m sim.compile`` into an empty ``NUMBA_CACHE_DIR`` [s]."""
    cache = tmp / "numba-cache"
    cache.mkdir()
    start = time.perf_counter()
    env = _env(repo, NUMBA_CACHE_DIR=str(cache))
    subprocess.run([sys.executable, "-m", "sim.compile"], cwd=repo, env=env, check=True)
    return round(time.perf_counter() - start, 1)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=3, help="warm runs (median reported)")
    parser.add_argument("--cold", action="store_true", help="also time the cold compile (about a minute)")
    parser.add_argument("--repo", type=Path, default=ROOT, help="the checkout to time (default: this one)")
    args = parser.parse_args()
    repo = args.repo.resolve()
    with tempfile.TemporaryDirectory(prefix="hushtune-startup-") as name:
        tmp = Path(name)
        warm_tune(repo, tmp, -1)  # warms the cache (compiling if it is cold) and the OS file cache
        runs = [warm_tune(repo, tmp, i) for i in range(args.reps)]
        cold = cold_compile(repo, tmp) if args.cold else None
    result: dict[str, Any] = {
        "repo": str(repo),
        "warm_tune_40_s": statistics.median(r["wall_s"] for r in runs),
        "evaluating_s": statistics.median(r["evaluating_s"] for r in runs),
        "active_s": statistics.median(r["active_s"] for r in runs),
        "runs": runs,
        "cold_compile_s": cold,
        "cpu_count": os.cpu_count(),
        "load_average_1min": round(os.getloadavg()[0], 2),
    }
    if repo == ROOT:
        RESULTS.parent.mkdir(parents=True, exist_ok=True)
        RESULTS.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
