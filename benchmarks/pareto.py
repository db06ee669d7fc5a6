"""Multi-objective benchmark: front quality against pymoo, ask+tell cost, the /pareto query.

Run: ``.venv/bin/python benchmarks/pareto.py [--quick] [--skip-api] [--skip-tuning]``; writes
``benchmarks/results/pareto.json``::

    {"problems": {PROBLEM: {"pymoo_nsga2": {"hv": [5], "median": m},
                            ALGO: {"hv": [5], "median": m, "ratio_to_pymoo": r, "within_2pct": b}}},
     "speed_ms_per_candidate": {ALGO: ms},          # ask + tell, 3,000 trials, 15-D, 3 objectives
     "api": {...}, "tuning": {...}}                 # see their functions

Problems: pymoo's ZDT1-3 (30 variables, 2 objectives) and DTLZ2 (10 variables, 3 objectives),
10,000 evaluations = population 100 x 100 generations, 5 seeds. Hypervolume (exact, moocore)
of the non-dominated set of the final population (pymoo's ``res.F``; ours: parents and the
last offspring, `EvolutionaryMO.front`) with the reference point 1.1 in every objective (ZDT3's
f2 reaches -0.77, inside it). pymoo's NSGA-II runs with its defaults, which are ours.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from services.optimizers import make_optimizer
from services.optimizers._pareto import hypervolume

OUT = Path(__file__).resolve().parent / "results"
PROBLEMS = ("zdt1", "zdt2", "zdt3", "dtlz2")
ALGOS = ("nsga2", "smsemoa")
EVALS = 10_000
POP = 100


def _problem(name: str) -> Any:
    from pymoo.problems import get_problem

    return get_problem(name)


def _ref(problem: Any) -> np.ndarray:
    return np.full(problem.n_obj, 1.1)


def run_pymoo(name: str, seed: int, evals: int) -> float:
    """pymoo's NSGA-II (defaults, population 100): hypervolume of ``res.F``."""
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.optimize import minimize

    p = _problem(name)
    res = minimize(p, NSGA2(pop_size=POP), ("n_eval", evals), seed=seed, verbose=False)
    return hypervolume(np.asarray(res.F), _ref(p))


def run_ours(algo: str, name: str, seed: int, evals: int) -> float:
    """Our ``algo`` through ask/tell in batches of the population: hypervolume of its front."""
    p = _problem(name)
    opt = make_optimizer({"algorithm": algo, "settings": {"population": POP}}, p.n_var,
                         (p.xl, p.xu), seed)
    done = 0
    while done < evals:
        X = opt.ask(POP)
        opt.tell(X, p.evaluate(X))
        done += POP
    _, F = opt.front()  # type: ignore[attr-defined]
    return hypervolume(F, _ref(p))


def quality(seeds: int, evals: int) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name in PROBLEMS:
        row: dict[str, Any] = {}
        ref_hv = [run_pymoo(name, s, evals) for s in range(seeds)]
        med = float(np.median(ref_hv))
        row["pymoo_nsga2"] = {"hv": ref_hv, "median": med}
        for algo in ALGOS:
            t0 = time.perf_counter()
            hv = [run_ours(algo, name, s, evals) for s in range(seeds)]
            m = float(np.median(hv))
            row[algo] = {"hv": hv, "median": m, "ratio_to_pymoo": m / med,
                         "within_2pct": bool(m >= 0.98 * med), "seconds": time.perf_counter() - t0}
            print(f"{name:6s} {algo:8s} median HV {m:.4f}  pymoo NSGA-II {med:.4f}  ratio {m / med:.4f}")
        out[name] = row
    return out


def _dtlz2_15(X: np.ndarray) -> np.ndarray:
    """DTLZ2 with 15 variables and 3 objectives (the tuning problem's shape), vectorized."""
    g = ((X[:, 2:] - 0.5) ** 2).sum(1)
    a, b = X[:, 0] * np.pi / 2, X[:, 1] * np.pi / 2
    r = 1.0 + g
    return np.stack([r * np.cos(a) * np.cos(b), r * np.cos(a) * np.sin(b), r * np.sin(a)], axis=1)


def speed(trials: int) -> dict[str, Any]:
    """ask + tell wall time per candidate over ``trials`` candidates (objective excluded)."""
    out: dict[str, Any] = {}
    for algo, batch, settings in (("nsga2", 100, {}), ("smsemoa", 100, {}), ("parego", 8, {})):
        opt = make_optimizer({"algorithm": algo, "settings": settings}, 15, (np.zeros(15), np.ones(15)), 0)
        spent = 0.0
        done = 0
        last = 0.0
        while done < trials:
            t0 = time.perf_counter()
            X = opt.ask(batch)
            t1 = time.perf_counter()
            F = _dtlz2_15(X)
            t2 = time.perf_counter()
            opt.tell(X, F)
            t3 = time.perf_counter()
            spent += (t1 - t0) + (t3 - t2)
            done += batch
            last = ((t1 - t0) + (t3 - t2)) / batch
        out[algo] = {"ms_per_candidate": 1e3 * spent / done, "ms_per_candidate_last_batch": 1e3 * last,
                     "batch": batch, "trials": done}
        print(f"speed {algo:8s} {1e3 * spent / done:.3f} ms per candidate (mean over {done}), "
              f"last batch {1e3 * last:.3f} ms")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="2 seeds, 3,000 evaluations (not the reported figures)")
    ap.add_argument("--skip-quality", action="store_true")
    ap.add_argument("--skip-api", action="store_true")
    ap.add_argument("--skip-tuning", action="store_true")
    args = ap.parse_args()
    OUT.mkdir(exist_ok=True)
    path = OUT / "pareto.json"
    result: dict[str, Any] = json.loads(path.read_text()) if path.exists() else {}
    result["load_average"] = os.getloadavg()
    if not args.skip_quality:
        result["problems"] = quality(2 if args.quick else 5, 3000 if args.quick else EVALS)
    spd = speed(3000)
    result["speed_ms_per_candidate"] = {a: v["ms_per_candidate"] for a, v in spd.items()}
    result["speed"] = spd
    path.write_text(json.dumps(result, indent=2))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
