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
``simulate_trace`` + ``ground_noise_map``. Table 5: seconds of simulation per evaluation and the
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

OUT = Path(__file__).resolve().parent / "results"
BATCH = 30
PROCESSES = 2
DEFAULT_ALGORITHMS = ("gwo", "pso", "ga", "cmaes", "bo", "random", "sac", "td3")
DEFAULT_EVALS = {"gwo": 1500, "pso": 1500, "ga": 1500, "cmaes": 1500, "random": 1500,
                 "bo": 300, "sac": 600, "td3": 600}
TABLE6_TERMS = ("mission_time", "attitude_oscillation", "overshoot", "power", "noise")
#: Paper Table 5 "algorithm overhead [%]" as printed (not in gains_and_bounds.json). GWO..TD3 equal
#: s_per_iteration / 15 s - 1; BO's printed 102.6 % does not (34.39 / 15 - 1 = 129.3 %).
PAPER_TABLE5_OVERHEAD_PCT = {"GWO": 13.6, "PSO": 15.8, "GA": 17.7, "SAC": 19.6, "TD3": 50.4, "BO": 102.6}
CASE_LABEL = {2: "case 2 (bounded, warm, calm)", 3: "case 3 (bounded, warm, Dryden, common seed)"}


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
    from sim.gains import GAIN_NAMES, named_gains
    scenario = training_scenario(case, seed)
    manual = named_gains("manual")
    spec = {"algorithm": algo, "settings": {"planned_evaluations": budget}}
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


# ----------------------------------------------------------------------------- unseen mission

def unseen_report(gains: np.ndarray, turbulence: bool) -> dict[str, Any]:
    """Cost terms and Table 7 indicators of one controller on ``unseen_test`` (seed 0)."""
    from sim.acoustics.noise_map import ground_noise_map
    from sim.engine import simulate_trace
    from sim.params import Scenario
    sc = Scenario.default("unseen_test", turbulence=turbulence)
    tr = simulate_trace(gains, sc, 0)
    nm = ground_noise_map(tr, sc.noise)
    ev = tr.evaluation
    return {"turbulence": turbulence, "seed": 0, "cost": ev.cost, "terms": ev.terms,
            "metrics": ev.metrics, "abort_reason": ev.abort_reason,
            "mean_spl_db": float(nm.mean_spl_db), "mean_spl_dba": float(nm.mean_spl_dba),
            "mean_swl_db": float(nm.mean_swl_db), "mean_power_w": float(ev.metrics["mean_power_w"])}


# ----------------------------------------------------------------------------- printing

def _pct(new: float, old: float) -> str:
    return f"{100.0 * (new - old) / old:+.1f}%" if old else "n/a"


def print_tables(res: dict[str, Any]) -> None:
    paper = res["paper"]
    cases = res["config"]["cases"]
    algos = res["config"]["algorithms"]
    runs = res["runs"]
    print("\nTable 4-like: best training cost (training_composite); paper value in brackets; "
          "unseen_test cost of the same gains (calm / turbulent seed 0)")
    def num(v: float | None, fmt: str = "8.1f") -> str:
        return format(v, fmt) if v is not None else f"{'-':>8s}"

    head = f"{'algo':7s} {'evals':>5s}"
    for c in cases:
        head += f" | c{c} train  [paper]   unseen" + ("  unseenT" if c == 3 else "")
    print(head)
    for a in algos:
        line = f"{a:7s} {res['config']['evals'][a]:5d}"
        for c in cases:
            r = runs[str(c)][a]
            line += (f" | {r['best_cost']:8.1f} {num(paper['table4_best_cost'][str(c)].get(a.upper()))}"
                     f" {r['unseen']['calm']['cost']:8.1f}")
            if c == 3:
                line += f" {r['unseen']['turbulent']['cost']:8.1f}"
        print(line)
    line = f"{'manual':7s} {1:5d}"
    for c in cases:
        b = res["manual"][str(c)]
        line += f" | {b['train_cost']:8.1f} {218.2:8.1f} {b['unseen']['calm']['cost']:8.1f}"
        if c == 3:
            line += f" {b['unseen']['turbulent']['cost']:8.1f}"
    print(line)
    for c in cases:
        for a in algos:
            r = runs[str(c)][a]
            if not r["improves_on_manual"]:
                print(f"  NOTE: {a} did not improve on the manual baseline in case {c} "
                      f"({r['best_cost']:.2f} >= {res['manual'][str(c)]['train_cost']:.2f}; its best own "
                      f"candidate cost {r['best_cost_excluding_warm_start']:.2f}, "
                      f"{r['n_aborted']}/{r['n_evaluations']} runs aborted)")

    t5 = paper["table5_seconds_per_iteration"]
    print(f"\nTable 5-like: simulation s/evaluation and optimizer overhead (ask+tell / simulation); "
          f"paper: s/iteration with a {t5['single_simulation']} s simulation")
    print(f"{'algo':7s} {'case':>4s} {'s/eval':>8s} {'ms/eval opt':>11s} {'overhead':>9s} {'wall s':>7s}"
          f" {'aborted':>7s} | {'paper s/it':>10s} {'paper ovh':>9s}")
    for c in cases:
        for a in algos:
            r = runs[str(c)][a]
            p = t5.get(a.upper())
            pov = f"{PAPER_TABLE5_OVERHEAD_PCT[a.upper()]:.1f}%" if p else "-"
            print(f"{a:7s} {c:4d} {r['seconds_per_evaluation']:8.4f} "
                  f"{1e3 * r['optimizer_seconds'] / r['n_evaluations']:11.3f} "
                  f"{r['optimizer_overhead_pct']:8.2f}% {r['wall_seconds']:7.1f} {r['n_aborted']:7d} | "
                  f"{num(p, '10.2f'):>10s} {pov:>9s}")

    t6 = paper["table6_unseen_mission_cost_terms"]
    t7 = paper["table7_unseen_mission_indicators"]
    for c in cases:
        best = min(algos, key=lambda a: runs[str(c)][a]["best_cost"])
        cond = "turbulent" if c == 3 else "calm"
        o = runs[str(c)][best]["unseen"][cond]
        b = res["manual"][str(c)]["unseen"][cond]
        print(f"\nTable 6-like ({CASE_LABEL[c]}): best = {best}, on unseen_test, "
              f"{'turbulence seed 0' if c == 3 else 'no turbulence'}; paper = GWO, case 3")
        print(f"{'term':22s} {'manual':>8s} {best:>8s} {'change':>8s} | {'paper base':>10s} "
              f"{'paper opt':>9s} {'change':>7s}")
        rows = [("total", b["cost"], o["cost"])] + [(k, b["terms"][k], o["terms"][k]) for k in TABLE6_TERMS]
        rows += [(k, b["terms"][k], o["terms"][k]) for k in b["terms"] if k not in TABLE6_TERMS]
        for k, vb, vo in rows:
            pb, po = t6["baseline"].get(k), t6["gwo_turbulence"].get(k)
            pp = (f"{pb:10.2f} {po:9.2f} {_pct(po, pb):>7s}" if pb is not None
                  else f"{'-':>10s} {'-':>9s} {'-':>7s}")
            print(f"{k:22s} {vb:8.2f} {vo:8.2f} {_pct(vo, vb):>8s} | {pp}")
        print(f"Table 7-like ({CASE_LABEL[c]}, {best}):")
        print(f"{'indicator':22s} {'manual':>8s} {best:>8s} {'change':>8s} | {'paper base':>10s} "
              f"{'paper opt':>9s} {'change':>7s}")
        for label, key, pkey, db in (("mean SPL recv [dB]", "mean_spl_db", "avg_spl_receivers_db", True),
                                     ("mean source SWL [dB]", "mean_swl_db", "avg_source_swl_db", True),
                                     ("mean power [W]", "mean_power_w", "avg_power_w", False)):
            pb, po = t7["baseline"][pkey], t7["gwo_turbulence"][pkey]
            ch = f"{o[key] - b[key]:+.2f}dB" if db else _pct(o[key], b[key])
            pch = f"{po - pb:+.2f}dB" if db else _pct(po, pb)
            print(f"{label:22s} {b[key]:8.2f} {o[key]:8.2f} {ch:>8s} | {pb:10.2f} {po:9.2f} {pch:>7s}")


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
