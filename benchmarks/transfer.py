"""Transfer report (issue 12): do gains tuned under one physics preset hold under the other?

Panel: manual, manual-damped, companion-gwo, the automated Ziegler-Nichols gains (paper
preset), ``realistic-reference`` (``sim.gains.realistic_reference``), and the best of a GWO run
under each preset (``--evaluations`` each, default 1,500: the issue's figure; bounded box, manual
warm start, training mission, moderate turbulence with one common seed, plus the realistic
preset's steady 5 m/s wind). Every set flies both presets on both missions over ``--seeds``
turbulence seeds (``services.transfer``). Also the issue's target check: ``unseen_test`` under
the realistic preset, moderate turbulence, 5 m/s wind, 16 seeds, the realistic-tuned best
against the manual gains and the paper-tuned best.

Prints a table and writes ``benchmarks/results/transfer.json`` with ``regret_paper_to_realistic``,
``regret_realistic_to_paper``, ``spearman_rank`` (and everything behind them).
``--quick``: 150 evaluations per run, 2 seeds, 4 seeds in the target check.

    python benchmarks/transfer.py [--quick] [--evaluations N] [--seeds N] [--seed S]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np

from services.baseline.ziegler_nichols import ziegler_nichols
from services.transfer import BEST_PAPER, BEST_REALISTIC, Conditions, mean_costs, report, tune
from sim.gains import named_gains, realistic_reference


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="150 evaluations per run, 2 seeds (a smoke run)")
    p.add_argument("--evaluations", type=int, default=None, help="evaluations per tuning run (1500)")
    p.add_argument("--seeds", type=int, default=None, help="turbulence seeds per mission (8)")
    p.add_argument("--seed", type=int, default=0, help="optimizer and training-gust seed (0)")
    args = p.parse_args(argv)
    evaluations = args.evaluations or (150 if args.quick else 1500)
    n_seeds = args.seeds or (2 if args.quick else 8)
    target_seeds = 4 if args.quick else 16
    cond = Conditions(seeds=tuple(range(100, 100 + n_seeds)))
    t0 = time.perf_counter()

    best_paper, train_paper = tune("paper", evaluations, args.seed, cond=cond)
    best_real, train_real = tune("realistic", evaluations, args.seed, cond=cond)
    t_tune = time.perf_counter() - t0
    zn = ziegler_nichols().gains
    panel = {
        "manual": named_gains("manual"),
        "manual-damped": named_gains("manual-damped"),
        "companion-gwo": named_gains("companion-gwo"),
        "ziegler-nichols": zn,
        "realistic-reference": realistic_reference(),
        BEST_PAPER: best_paper,
        BEST_REALISTIC: best_real,
    }
    result = report(panel, cond)
    target = dataclasses.replace(cond, missions=("unseen_test",), seeds=tuple(range(200, 200 + target_seeds)))
    names = ["manual", BEST_PAPER, BEST_REALISTIC]
    tc = mean_costs(np.stack([panel[n] for n in names]), "realistic", target)
    target_costs = dict(zip(names, (float(c) for c in tc), strict=True))
    result.update({
        "evaluations_per_run": evaluations,
        "algorithm": "gwo",
        "training_cost": {"paper": train_paper, "realistic": train_real},
        "target_check": {
            "mission": "unseen_test", "physics": "realistic", "w20_knots": cond.w20_knots,
            "wind_speed_6m_m_s": cond.wind_speed_6m_m_s, "seeds": target_seeds, "mean_cost": target_costs,
            "improvement_vs_manual_pct":
                100.0 * (1.0 - target_costs[BEST_REALISTIC] / target_costs["manual"]),
            "beats_paper_tuned": target_costs[BEST_REALISTIC] < target_costs[BEST_PAPER],
        },
        "quick": bool(args.quick),
        "wall_s": time.perf_counter() - t0,
        "tuning_wall_s": t_tune,
    })
    print(f"{'gain set':22s} {'paper':>10s} {'rank':>4s} {'realistic':>10s} {'rank':>4s}")
    for name, row in result["panel"].items():
        print(f"{name:22s} {row['cost_paper']:10.1f} {row['rank_paper']:4d} "
              f"{row['cost_realistic']:10.1f} {row['rank_realistic']:4d}")
    print(f"spearman_rank {result['spearman_rank']:.3f}, regret_paper_to_realistic "
          f"{result['regret_paper_to_realistic']:.1f}, regret_realistic_to_paper "
          f"{result['regret_realistic_to_paper']:.1f} ({evaluations} evaluations per run, {n_seeds} seeds)")
    tcheck = result["target_check"]
    print(f"target (unseen_test, realistic, 30 kt + 5 m/s, {target_seeds} seeds): " + ", ".join(
        f"{k} {v:.1f}" for k, v in target_costs.items())
        + f"; {tcheck['improvement_vs_manual_pct']:.0f} % below manual")
    out = Path(__file__).resolve().parent / "results"
    out.mkdir(exist_ok=True)
    (out / "transfer.json").write_text(json.dumps(result, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
