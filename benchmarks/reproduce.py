"""``hushtune reproduce --quick`` wall time (issue 17: under 5 minutes on this machine).

Runs ``python -m services.cli reproduce --quick`` on a fresh SQLite database (a temporary
directory) with the default local pool, through the study service as a user would, and times it
from start to exit (creating the campaign, driving its six studies, flying the unseen mission,
building Tables 4-7). Writes ``benchmarks/results/reproduce.json`` with ``quick_wall_s``, the
limit and the Table 4 cells of the run.

Run: ``.venv/bin/python benchmarks/reproduce.py``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "benchmarks" / "results"
LIMIT_S = 300.0


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        url = f"sqlite:///{Path(tmp) / 'reproduce.db'}"
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        t0 = time.perf_counter()
        out = subprocess.run(
            [sys.executable, "-m", "services.cli", "reproduce", "--quick", "--db", url, "--json"],
            cwd=ROOT, env=env, capture_output=True, text=True, check=False,
        )
        wall = time.perf_counter() - t0
    if out.returncode != 0:
        sys.exit(f"reproduce --quick failed ({out.returncode}): {out.stderr[-2000:]}")
    data = json.loads(out.stdout)
    table4 = {row["algorithm"]: {c: cell["ours"] for c, cell in row["cases"].items()}
              for row in data["tables"]["table4"]["rows"]}
    result = {"quick_wall_s": round(wall, 1), "limit_s": LIMIT_S, "within_limit": wall < LIMIT_S,
              "config": data["config"], "table4_best_cost": table4}
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "reproduce.json").write_text(json.dumps(result, indent=1))
    print(f"hushtune reproduce --quick: {wall:.1f} s (limit {LIMIT_S:.0f} s); Table 4 {table4}")


if __name__ == "__main__":
    main()
