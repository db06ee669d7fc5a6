"""Paper-comparison campaign: the paper's test cases 2 and 3 (Section 3.2, Tables 4-7) on hushtune.

Run: ``.venv/bin/python benchmarks/campaign.py [--cases 2,3] [--algorithms gwo,pso,...]
[--evals N | --evals gwo=1500,bo=300] [--seed 0] [--executor auto|pool|inproc] [--out NAME]``;
writes ``benchmarks/results/campaign.json``. Default: cases 2 and 3, all eight algorithms
(gwo, pso, ga, cmaes, bo, random, sac, td3); about 9-10 min on the shared 2-core machine.

Test case 2: bounded box (``sim.gains.bounded_box``), warm start = the manual Ziegler-Nichols
gains, no turbulence, on ``training_composite``. Test case 3: the same with Dryden turbulence and
``common`` seeding (``seed_mode="fixed"``: one gust realisation, ``--seed``, for every trial, so
candidates are compared on equal terms). Each run has an evaluation budget (default 1,500 for the
metaheuristics, CMA-ES and random search, 300 for BO, 600 for SAC/TD3) given to the optimizer as
``planned_evaluations``, asked in batches of one population (30) and evaluated with
``sim.engine.evaluate``, either in-process (numba ``prange`` over the batch) or on a pool of two
spawned processes with ``NUMBA_NUM_THREADS=1``; ``--executor auto`` times both on the same batch
first and keeps the faster.

The paper ran a 14 h wall-time budget at 15 s per simulation (about 3,000 evaluations); the
budgets here are smaller, so Table 4 compares orders of magnitude and rankings, not digits.
The paper's baseline is J = 218.2 (ours: the manual gains' cost on the same scenario).

Afterwards the best controller of each run flies ``unseen_test`` (no turbulence; for case 3 also
with turbulence seed 0): cost decomposition next to the manual baseline (Table 6; the change is
printed as (optimized - baseline) / baseline, so reductions are negative as in the paper's table)
and the Table 7 indicators (mean SPL at the receivers, mean source SWL, mean electrical power) from
``simulate_trace`` + ``ground_noise_map``. The tables are built and printed by
``services.studies.paper_tables`` (as ``hushtune reproduce``, which runs the same cases as a
campaign through the study service). Table 5: seconds of simulation per evaluation and the
optimizer overhead = time in ask + tell / time in simulation.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import multiprocessing as mp
import os
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from services.studies.paper_tables import build_tables, format_tables, unseen_report

OUT = Path(__file__).resolve().parent / "results"
BATCH = 30
PROCESSES = 2
DEFAULT_ALGORITHMS = ("gwo", "pso", "ga", "cmaes", "bo", "random", "sac", "td3")
DEFAULT_EVALS = {"gwo": 1500, "pso": 1500, "ga": 1500, "cmaes": 1500, "random": 1500,
                 "bo": 300, "sac": 600, "td3": 600}


# ----------------------------------------------------------------------------- scenarios

def training_scenario(case: int, seed: int) -> Any:
    """The training scenario of test case 2 (calm) or 3 (turbulence, one fixed seed for all)."""
    from sim.params import Scenario
    if case == 2:
        return Scenario.default("training_composite", turbulence=False)
    sc = Scenario.default("training_composite", turbulence=True)
    return sc.replace(turbulence=dataclasses.replace(sc.turbulence, seed_mode="fixed", fixed_seed=seed))


def paper_results() -> dict[str, Any]:
    """The paper's Tables 4-7 (shipped copy of gains_and_bounds.json)."""
    path = Path(__file__).resolve().parents[1] / "sim" / "assets" / "gains_and_bounds.json"
    return json.loads(path.read_text())["paper_results"]


# ----------------------------------------------------------------------------- evaluation

def _init_worker() -> None:
    # NUMBA_NUM_THREADS=1 is already in the environment the parent spawned us with; this only
    # makes sure, and compiles (cached) kernels before the first timed batch.
    import numba
    numba.set_num_threads(1)
    import sim.engine  # noqa: F401


def _worker_eval(args: tuple[Any, np.ndarray, np.ndarray]) -> list[Any]:
    from sim.engine import evaluate
    scenario, X, seeds = args
    return evaluate(X, scenario, seeds)


class Evaluator:
    """Evaluate a batch of candidates in-process or on a pool of spawned processes."""

    def __init__(self, mode: str, processes: int = PROCESSES) -> None:
        if mode not in ("pool", "inproc"):
            raise ValueError(f"executor must be 'pool' or 'inproc', got {mode!r}")
        self.mode = mode
        self.processes = processes
        self.pool: Any = None
        if mode == "pool":
            old = os.environ.get("NUMBA_NUM_THREADS")
            # Children read the variable when numba is imported; the parent's numba is unaffected.
            os.environ["NUMBA_NUM_THREADS"] = "1"
            try:
                self.pool = mp.get_context("spawn").Pool(processes, initializer=_init_worker)
            finally:
                if old is None:
                    os.environ.pop("NUMBA_NUM_THREADS", None)
                else:
                    os.environ["NUMBA_NUM_THREADS"] = old

    def __call__(self, X: np.ndarray, scenario: Any, seeds: np.ndarray) -> list[Any]:
        if self.pool is None:
            from sim.engine import evaluate
            return evaluate(X, scenario, seeds)
        # Two chunks per process so that one slow (long) mission does not idle the other core.
        n_chunks = min(len(X), 2 * self.processes)
        parts = np.array_split(np.arange(len(X)), n_chunks)
        out = self.pool.map(_worker_eval, [(scenario, X[p], seeds[p]) for p in parts], chunksize=1)
        return [e for chunk in out for e in chunk]

    def close(self) -> None:
        if self.pool is not None:
            self.pool.close()
            self.pool.join()
            self.pool = None


def pick_executor(choice: str, seed: int) -> tuple[Evaluator, dict[str, Any]]:
    """The requested evaluator; for ``auto`` the faster of pool / in-process on one batch."""
    if choice != "auto":
        return Evaluator(choice), {"chosen": choice}
    from sim.gains import bounded_box, named_gains
    lo, hi = bounded_box()
    rng = np.random.default_rng(seed)
    # Candidates like an optimizer's: the manual gains perturbed inside the box.
    X = np.clip(named_gains("manual") * rng.uniform(0.5, 1.5, (BATCH, lo.size)), lo, hi)
    sc = training_scenario(2, seed)
    seeds = np.full(BATCH, seed)
    timings: dict[str, float] = {}
    keep: dict[str, Evaluator] = {}
    for mode in ("inproc", "pool"):
        ev = Evaluator(mode)
        ev(X, sc, seeds)  # warm-up (JIT cache load, process start)
        reps = []
        for _ in range(2):
            t = time.perf_counter()
            ev(X, sc, seeds)
            reps.append(time.perf_counter() - t)
        timings[mode] = min(reps) / BATCH
        keep[mode] = ev
    chosen = min(timings, key=timings.__getitem__)
    for mode, ev in keep.items():
        if mode != chosen:
            ev.close()
    return keep[chosen], {"chosen": chosen, "seconds_per_evaluation": timings}


# ----------------------------------------------------------------------------- one run

def run_one(algo: str, case: int, budget: int, seed: int, evaluator: Evaluator) -> dict[str, Any]:
    """One optimizer run of ``budget`` evaluations on the case's training scenario."""
    from services.optimizers import make_optimizer
    from services.studies.campaigns import PAPER_SETTINGS  # the paper's GWO schedule, as reproduce
    from sim.gains import GAIN_NAMES, named_gains
    scenario = training_scenario(case, seed)
    manual = named_gains("manual")
    spec = {"algorithm": algo, "settings": {"planned_evaluations": budget, **PAPER_SETTINGS.get(algo, {})}}
    t_opt = t_sim = 0.0
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # warm start clipped into the box, if ever
        t = time.perf_counter()
        opt = make_optimizer(spec, len(GAIN_NAMES), "bounded", seed, warm_start=manual)
        t_opt += time.perf_counter() - t
    best_cost, best_x, best_eval = np.inf, manual, None
    best_own = np.inf  # best candidate other than the warm start itself
    n = n_abort = 0
    curve: list[list[float]] = []
    while n < budget:
        k = min(BATCH, budget - n)
        t = time.perf_counter()
        X = opt.ask(k)
        t_opt += time.perf_counter() - t
        t = time.perf_counter()
        evs = evaluator(X, scenario, np.full(k, seed, dtype=np.int64))
        t_sim += time.perf_counter() - t
        costs = np.array([e.cost for e in evs])
        t = time.perf_counter()
        opt.tell(X, costs)
        t_opt += time.perf_counter() - t
        n += k
        n_abort += sum(e.abort_reason is not None for e in evs)
        own = ~np.all(np.isclose(X, manual, rtol=1e-12, atol=0.0), axis=1)
        if own.any():
            best_own = min(best_own, float(costs[own].min()))
        i = int(np.argmin(costs))
        if costs[i] < best_cost:
            best_cost, best_x, best_eval = float(costs[i]), X[i].copy(), evs[i]
        curve.append([n, best_cost, time.perf_counter() - t0])
    return {"algorithm": algo, "case": case, "budget": budget, "seed": seed,
            "best_cost": best_cost, "best_terms": best_eval.terms, "best_metrics": best_eval.metrics,
            "best_abort_reason": best_eval.abort_reason, "best_cost_excluding_warm_start": best_own,
            "best_gains": dict(zip(GAIN_NAMES, map(float, best_x), strict=True)),
            "n_evaluations": n, "n_aborted": n_abort,
            "sim_seconds": t_sim, "optimizer_seconds": t_opt, "wall_seconds": time.perf_counter() - t0,
            "seconds_per_evaluation": t_sim / n, "optimizer_overhead_pct": 100.0 * t_opt / t_sim,
            "curve": curve}


# ----------------------------------------------------------------------------- tables

def table_input(res: dict[str, Any]) -> dict[str, Any]:
    """This benchmark's results in the form ``services.studies.paper_tables.build_tables`` takes."""
    runs = {
        c: {a: {"best_cost": r["best_cost"], "evaluations": r["n_evaluations"], "failed": r["n_aborted"],
                "wall_seconds": r["wall_seconds"],
                "seconds_per_evaluation": r["wall_seconds"] / r["n_evaluations"],
                "simulation_seconds_per_evaluation": r["seconds_per_evaluation"],
                "overhead_pct": r["optimizer_overhead_pct"], "unseen": r["unseen"]}
            for a, r in by_algo.items()}
        for c, by_algo in res["runs"].items()
    }
    manual = {c: {"train_cost": m["train_cost"], "unseen": m["unseen"]} for c, m in res["manual"].items()}
    return {"cases": res["config"]["cases"], "algorithms": res["config"]["algorithms"],
            "manual": manual, "runs": runs}


def print_tables(res: dict[str, Any]) -> None:
    print()
    print(format_tables(build_tables(table_input(res))))
    for c in res["config"]["cases"]:
        for a in res["config"]["algorithms"]:
            r = res["runs"][str(c)][a]
            if not r["improves_on_manual"]:
                print(f"  NOTE: case {c} {a}: its best own candidate cost "
                      f"{r['best_cost_excluding_warm_start']:.2f}, "
                      f"{r['n_aborted']}/{r['n_evaluations']} runs aborted")


# ----------------------------------------------------------------------------- main

def _parse_evals(text: str | None, algos: list[str]) -> dict[str, int]:
    evals = {a: DEFAULT_EVALS[a] for a in algos}
    if not text:
        return evals
    for part in text.split(","):
        name, _, val = part.rpartition("=")
        try:
            n = int(val)
        except ValueError:
            sys.exit(f"--evals: {val!r} is not an integer")
        if n < 1:
            sys.exit("--evals: budgets must be >= 1")
        if name:
            if name not in evals:
                sys.exit(f"--evals: {name!r} is not among --algorithms")
            evals[name] = n
        else:
            evals = dict.fromkeys(evals, n)
    return evals


def main() -> None:
    from services.optimizers import ALGORITHMS
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--algorithms", default=",".join(DEFAULT_ALGORITHMS),
                    help=f"comma list from {','.join(ALGORITHMS)} (default %(default)s)")
    ap.add_argument("--cases", default="2,3",
                    help="comma list of test cases, 2 and/or 3 (default %(default)s)")
    ap.add_argument("--evals", default=None,
                    help="budget for every algorithm (N) or per algorithm (gwo=1500,bo=300); "
                         "default 1500, bo 300, sac/td3 600")
    ap.add_argument("--seed", type=int, default=0, help="optimizer seed and case-3 gust seed (default 0)")
    ap.add_argument("--out", default="campaign.json", help="file name under benchmarks/results/")
    ap.add_argument("--executor", choices=("auto", "pool", "inproc"), default="auto",
                    help="batch evaluation: 2-process pool, in-process, or time both (default auto)")
    args = ap.parse_args()
    algos = [a.strip() for a in args.algorithms.split(",") if a.strip()]
    bad = [a for a in algos if a not in ALGORITHMS]
    if bad or not algos:
        sys.exit(f"--algorithms: unknown {bad}; choose from {','.join(ALGORITHMS)}")
    try:
        cases = sorted({int(c) for c in args.cases.split(",")})
    except ValueError:
        sys.exit("--cases: a comma list of 2 and 3")
    if not cases or any(c not in (2, 3) for c in cases):
        sys.exit("--cases: a comma list of 2 and 3")
    if args.seed < 0:
        sys.exit("--seed must be >= 0")
    evals = _parse_evals(args.evals, algos)
    if any(a in ("sac", "td3") for a in algos):
        import torch
        torch.set_num_threads(1)

    from sim.engine import evaluate
    from sim.gains import named_gains
    t_start = time.perf_counter()
    evaluator, exec_info = pick_executor(args.executor, args.seed)
    print(f"executor: {exec_info}", flush=True)
    manual = named_gains("manual")
    res: dict[str, Any] = {
        "config": {"cases": cases, "algorithms": algos, "evals": evals, "seed": args.seed, "batch": BATCH,
                   "mission_train": "training_composite", "mission_test": "unseen_test",
                   "executor": exec_info, "case3_seeding": "common (seed_mode=fixed, fixed_seed=--seed)"},
        "paper": paper_results(), "manual": {}, "runs": {}}
    unseen_manual = {"calm": unseen_report(manual, False), "turbulent": unseen_report(manual, True)}
    try:
        for c in cases:
            sc = training_scenario(c, args.seed)
            base = evaluate(manual[None, :], sc, [args.seed])[0]
            res["manual"][str(c)] = {"train_cost": base.cost, "train_terms": base.terms,
                                     "unseen": {"calm": unseen_manual["calm"]}
                                     | ({"turbulent": unseen_manual["turbulent"]} if c == 3 else {})}
            res["runs"][str(c)] = {}
            for a in algos:
                r = run_one(a, c, evals[a], args.seed, evaluator)
                x = np.array(list(r["best_gains"].values()))
                r["unseen"] = {"calm": unseen_report(x, False)}
                if c == 3:
                    r["unseen"]["turbulent"] = unseen_report(x, True)
                r["improves_on_manual"] = r["best_cost"] < base.cost
                res["runs"][str(c)][a] = r
                print(f"case {c} {a:7s} best {r['best_cost']:8.2f} (manual {base.cost:.2f}) "
                      f"{r['n_evaluations']} evals {r['wall_seconds']:6.1f} s "
                      f"[total {time.perf_counter() - t_start:6.0f} s]", flush=True)
    finally:
        evaluator.close()
    res["wall_time_s"] = time.perf_counter() - t_start
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / args.out).write_text(json.dumps(res, indent=1))
    print_tables(res)
    print(f"\nwall time {res['wall_time_s']:.0f} s; wrote {OUT / args.out}")


if __name__ == "__main__":
    main()
