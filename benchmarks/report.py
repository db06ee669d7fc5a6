"""``hushtune report`` of a 3,000-trial study (issue 17: under 15 s on this machine).

A real study is tuned first (``hushtune tune``, GWO, 3,000 evaluations on a two-waypoint mission
so the tuning itself takes about a minute), then ``hushtune report study:ID --mission unseen_test``
is timed end to end as a user runs it (a fresh process: imports, the read layer over 3,000 trials,
the baseline and the best flown on the whole unseen mission with their noise maps, every figure).

Figures (``benchmarks/results/report.json``): ``report_3000_trials_s`` (median of ``--reps``),
``runs``, ``trials``, ``figures``, ``html_bytes``.

Run: ``.venv/bin/python benchmarks/report.py [--reps 3] [--trials 3000]``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results" / "report.json"
HOP = [{"x": 0.0, "y": 0.0, "z": 5.0}, {"x": 5.0, "y": 0.0, "z": 5.0}]


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ)
    env.pop("HUSHTUNE_DATABASE_URL", None)
    env.update({"PYTHONPATH": str(ROOT), "PYTHONUNBUFFERED": "1"})
    return subprocess.run([sys.executable, "-m", "services.cli", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, check=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=3)
    parser.add_argument("--trials", type=int, default=3000)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        db = f"sqlite:///{Path(tmp) / 'bench.db'}"
        mission = Path(tmp) / "hop.json"
        mission.write_text(json.dumps(HOP))
        _run("db", "upgrade", "--db", db)
        out = json.loads(_run("tune", "--db", db, "--algorithm", "gwo", "--mission", str(mission),
                              "--max-evals", str(args.trials), "--json").stdout)
        sid = int(out["study_id"])
        runs = []
        for rep in range(args.reps):
            folder = Path(tmp) / f"report-{rep}"
            start = time.perf_counter()
            _run("report", f"study:{sid}", "--mission", "unseen_test", "--db", db, "--out", str(folder))
            runs.append(time.perf_counter() - start)
        figures = sorted(p.name for p in folder.glob("*.png"))
        html_bytes = (folder / "report.html").stat().st_size
    result = {
        "report_3000_trials_s": statistics.median(runs),
        "runs": runs,
        "trials": args.trials,
        "figures": figures,
        "html_bytes": html_bytes,
    }
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
