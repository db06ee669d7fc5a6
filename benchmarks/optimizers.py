"""Optimizer benchmark: quality on shifted/centred test functions, overheads, BO latency, state size.

Run: ``.venv/bin/python benchmarks/optimizers.py [--quick]``; writes
``benchmarks/results/optimizers.json`` with the layout of issue 5::

    {"quality": {ALGO: {FUNCTION: {"shifted": median_best, "centred": median_best}}},
     "budget": {ALGO: evaluations}, "overhead_ms_per_candidate": {ALGO: ms},
     "bo_seconds_per_suggestion": {"100": s, "500": s, "1000": s, "3000": s},
     "state_bytes": {ALGO: n}}

and ``benchmarks/results/optimizers_vs_random.json`` with random search's medians at
BO's and SAC/TD3's smaller budgets, so every method is also compared at equal cost.

Problems: 15-D Sphere and Rastrigin on [-5.12, 5.12], Rosenbrock on [-5, 10],
Ackley on [-32.768, 32.768]. "centred": the optimum at the centre of the box;
"shifted": per run a seeded random optimum with every coordinate 20-40 % of the
range away from the centre (so 10-30 % from a wall). Batches of 30. Budgets:
3,000 evaluations x 5 seeds (BO: 300 x 3; SAC, TD3: 1,000 x 5). Every run gets
``planned_evaluations`` = its budget (used by GWO's schedule). ``--quick`` uses 2
seeds and a third of the budgets (not the reported configuration).

Overhead is the time spent in ask + tell (the objective excluded) over all
candidates of all quality runs. BO latency: one suggestion (``ask(1)``, a full
model fit included) after 100, 500, 1,000 and 3,000 observed trials of a BO run on
shifted Rastrigin. State size: ``len(json.dumps(state()))`` after 3,000 evaluations
on shifted Sphere.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from services.optimizers import ALGORITHMS, make_optimizer

D = 15
BATCH = 30
OUT = Path(__file__).resolve().parent / "results"


def sphere(z: np.ndarray) -> np.ndarray:
    return (z * z).sum(1)


def rosenbrock(z: np.ndarray) -> np.ndarray:
    return (100.0 * (z[:, 1:] - z[:, :-1] ** 2) ** 2 + (1.0 - z[:, :-1]) ** 2).sum(1)


def rastrigin(z: np.ndarray) -> np.ndarray:
    return 10.0 * z.shape[1] + (z * z - 10.0 * np.cos(2 * np.pi * z)).sum(1)


def ackley(z: np.ndarray) -> np.ndarray:
    return (-20.0 * np.exp(-0.2 * np.sqrt((z * z).mean(1))) - np.exp(np.cos(2 * np.pi * z).mean(1))
            + 20.0 + np.e)


#: name -> (function, box lower, box upper, location of its natural optimum)
FUNCTIONS = {
    "sphere": (sphere, -5.12, 5.12, 0.0),
    "rosenbrock": (rosenbrock, -5.0, 10.0, 1.0),
    "rastrigin": (rastrigin, -5.12, 5.12, 0.0),
    "ackley": (ackley, -32.768, 32.768, 0.0),
}


def problem(name: str, variant: str, seed: int):
    """(objective, lower, upper): the function with its optimum moved to ``o``."""
    f, lo, hi, xstar = FUNCTIONS[name]
    centre, span = (lo + hi) / 2.0, hi - lo
    if variant == "centred":
        o = np.full(D, centre)
    else:
        rng = np.random.default_rng([seed, list(FUNCTIONS).index(name), 99])
        o = centre + rng.choice([-1.0, 1.0], D) * rng.uniform(0.2, 0.4, D) * span
    return (lambda X: f(X - o + xstar)), np.full(D, lo), np.full(D, hi)


def run_once(algo: str, name: str, variant: str, seed: int, budget: int) -> tuple[float, float, object]:
    """(best value, seconds in ask+tell, optimizer)."""
    f, lo, hi = problem(name, variant, seed)
    opt = make_optimizer({"algorithm": algo, "settings": {"planned_evaluations": budget}}, D, (lo, hi), seed)
    spent = 0.0
    best = np.inf
    done = 0
    while done < budget:
        n = min(BATCH, budget - done)
        t = time.perf_counter()
        X = opt.ask(n)
        spent += time.perf_counter() - t
        c = f(X)
        best = min(best, float(c.min()))
        t = time.perf_counter()
        opt.tell(X, c)
        spent += time.perf_counter() - t
        done += n
    return best, spent, opt


def bo_latency(sizes: list[int]) -> dict[str, float]:
    f, lo, hi = problem("rastrigin", "shifted", 0)
    opt = make_optimizer({"algorithm": "bo"}, D, (lo, hi), 0)
    out: dict[str, float] = {}
    for h in sizes:
        while opt.n_told < h:
            X = opt.ask(min(BATCH, h - opt.n_told))
            opt.tell(X, f(X))
        t = time.perf_counter()
        X = opt.ask(1)
        out[str(h)] = time.perf_counter() - t
        opt.tell(X, f(X))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="2 seeds and a third of the budgets (smoke run)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    budget = {a: 3000 for a in ALGORITHMS} | {"bo": 300, "sac": 1000, "td3": 1000}
    seeds = {a: 5 for a in ALGORITHMS} | {"bo": 3}
    if args.quick:
        budget = {a: b // 3 for a, b in budget.items()}
        seeds = {a: 2 for a in ALGORITHMS}
    quality: dict[str, dict[str, dict[str, float]]] = {}
    overhead: dict[str, float] = {}
    for algo in ALGORITHMS:
        spent, cands = 0.0, 0
        quality[algo] = {}
        for name in FUNCTIONS:
            quality[algo][name] = {}
            for variant in ("shifted", "centred"):
                bests = []
                for seed in range(seeds[algo]):
                    b, s, _ = run_once(algo, name, variant, seed, budget[algo])
                    bests.append(b)
                    spent += s
                    cands += budget[algo]
                quality[algo][name][variant] = float(np.median(bests))
        overhead[algo] = 1e3 * spent / cands
        print(f"{algo:7s} done  ({time.perf_counter() - t0:6.0f} s)", flush=True)
    # random search at the smaller budgets, for comparisons at equal cost
    vs_random: dict[str, dict[str, dict[str, float]]] = {}
    for b in sorted({budget["bo"], budget["sac"]}):
        vs_random[str(b)] = {
            name: {v: float(np.median([run_once("random", name, v, s, b)[0] for s in range(5)]))
                   for v in ("shifted", "centred")} for name in FUNCTIONS}
    sizes = [100, 500, 1000, 3000] if not args.quick else [100, 500]
    bo_s = bo_latency(sizes)
    print(f"bo latency done ({time.perf_counter() - t0:6.0f} s)", flush=True)
    n_state = 3000 if not args.quick else 600
    state_bytes = {a: len(json.dumps(run_once(a, "sphere", "shifted", 0, n_state)[2].state()))
                   for a in ALGORITHMS}
    result = {"quality": quality, "budget": budget, "overhead_ms_per_candidate": overhead,
              "bo_seconds_per_suggestion": bo_s, "state_bytes": state_bytes}
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "optimizers.json").write_text(json.dumps(result, indent=1))
    (OUT / "optimizers_vs_random.json").write_text(json.dumps(
        {"random_at_budget": vs_random, "quick": args.quick, "seeds": seeds}, indent=1))

    for variant in ("shifted", "centred"):
        print(f"\nmedian best value, {variant} optimum")
        print(f"{'algo':7s} {'budget':>6s} " + " ".join(f"{n:>11s}" for n in FUNCTIONS) + "  beats random")
        for algo in ALGORITHMS:
            ref = (quality["random"] if budget[algo] == budget["random"]
                   else vs_random[str(budget[algo])])
            row = quality[algo]
            beats = all(row[n][variant] < ref[n][variant] for n in FUNCTIONS) if algo != "random" else ""
            print(f"{algo:7s} {budget[algo]:6d} " + " ".join(f"{row[n][variant]:11.4g}" for n in FUNCTIONS)
                  + f"  {beats}")
        for b, tab in vs_random.items():
            print(f"{'random':7s} {int(b):6d} " + " ".join(f"{tab[n][variant]:11.4g}" for n in FUNCTIONS))
    print("\noverhead ms/candidate: " + ", ".join(f"{a} {v:.4f}" for a, v in overhead.items()))
    print("BO s/suggestion (ask(1) incl. fit): " + ", ".join(f"{k}: {v:.3f}" for k, v in bo_s.items()))
    print("state bytes: " + ", ".join(f"{a} {v}" for a, v in state_bytes.items()))
    print(f"total {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
