"""The paper's Tables 4-7 from a campaign's results, with the paper's numbers beside ours.

One implementation for ``hushtune reproduce`` (studies run through the study service) and
``benchmarks/campaign.py`` (the same runs outside it). Both hand `build_tables` the same
JSON-able *results*::

    {"cases": [2, 3], "algorithms": ["gwo", ...],
     "manual": {"2": {"train_cost": J, "unseen": {"calm": UNSEEN, "turbulent": UNSEEN}}},
     "runs": {"2": {"gwo": {"best_cost": J, "evaluations": n, "failed": k, "wall_seconds": s,
                            "seconds_per_evaluation": s, "simulation_seconds_per_evaluation": s,
                            "overhead_pct": p, "unseen": {"calm": UNSEEN, ...}}}}}

where ``UNSEEN`` is `unseen_report` of the run's best gains (``turbulent`` only for case 3: the
paper's Tables 6-7 fly the turbulence-trained controller with turbulence). Table 6's change is
``(optimized - baseline) / baseline``, so reductions are negative, as the paper's printed values.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from services.studies import paper_values as paper

UNSEEN_MISSION = "unseen_test"
UNSEEN_SEED = 0
CASE_LABEL = {
    1: "case 1 (wide box, no warm start, calm)",
    2: "case 2 (bounded, warm start, calm)",
    3: "case 3 (bounded, warm start, Dryden turbulence, common seed)",
}


def unseen_report(gains: Sequence[float], turbulence: bool) -> dict[str, Any]:
    """Cost terms and Table 7 indicators of one controller on ``unseen_test`` (seed 0)."""
    import numpy as np

    from sim.acoustics.noise_map import ground_noise_map
    from sim.engine import simulate_trace
    from sim.params import Scenario

    sc = Scenario.default(UNSEEN_MISSION, turbulence=turbulence)
    tr = simulate_trace(np.asarray(gains, dtype=float), sc, UNSEEN_SEED)
    nm = ground_noise_map(tr, sc.noise)
    ev = tr.evaluation
    return {
        "turbulence": turbulence,
        "seed": UNSEEN_SEED,
        "cost": float(ev.cost),
        "terms": {k: float(v) for k, v in ev.terms.items()},
        "abort_reason": ev.abort_reason,
        "mean_spl_db": float(nm.mean_spl_db),
        "mean_spl_dba": float(nm.mean_spl_dba),
        "mean_swl_db": float(nm.mean_swl_db),
        "mean_power_w": float(ev.metrics["mean_power_w"]),
    }


def unseen_conditions(case: int) -> list[str]:
    """The unseen-mission flights of a case: calm, and for case 3 also turbulent."""
    return ["calm", "turbulent"] if case == 3 else ["calm"]


def _change_pct(new: float | None, old: float | None) -> float | None:
    if new is None or old is None or old == 0:
        return None
    return 100.0 * (new - old) / old


def best_algorithm(results: dict[str, Any], case: int) -> str | None:
    """The algorithm with the lowest best cost on ``case`` (None if no run has one)."""
    runs = results["runs"].get(str(case), {})
    have = [a for a in results["algorithms"] if a in runs and runs[a].get("best_cost") is not None]
    return min(have, key=lambda a: runs[a]["best_cost"]) if have else None


def build_tables(results: dict[str, Any]) -> dict[str, Any]:
    """Tables 4-7 as JSON-able rows, each value of ours beside the paper's (None where it has none)."""
    cases = [int(c) for c in results["cases"]]
    algos = list(results["algorithms"])
    runs, manual = results["runs"], results["manual"]

    t4_rows = []
    for a in algos:
        cells = {}
        for c in cases:
            r = runs.get(str(c), {}).get(a)
            cells[str(c)] = {
                "ours": None if r is None else r.get("best_cost"),
                "paper": paper.TABLE4_BEST_COST.get(c, {}).get(a.upper()),
                "evaluations": None if r is None else r.get("evaluations"),
                "unseen": {k: v["cost"] for k, v in ((r or {}).get("unseen") or {}).items()},
            }
        t4_rows.append({"algorithm": a, "cases": cells})
    t4_manual = {
        str(c): {
            "ours": manual[str(c)]["train_cost"],
            "paper": paper.BASELINE_COST,
            "unseen": {k: v["cost"] for k, v in manual[str(c)]["unseen"].items()},
        }
        for c in cases
        if str(c) in manual
    }
    notes = []
    for c in cases:
        base = (manual.get(str(c)) or {}).get("train_cost")
        for a in algos:
            r = runs.get(str(c), {}).get(a)
            if (
                r is not None
                and base is not None
                and r.get("best_cost") is not None
                and r["best_cost"] >= base
            ):
                notes.append(
                    f"{a} did not improve on the manual baseline in case {c} "
                    f"({r['best_cost']:.2f} >= {base:.2f})"
                )

    t5_rows = []
    for c in cases:
        for a in algos:
            r = runs.get(str(c), {}).get(a)
            if r is None:
                continue
            t5_rows.append(
                {
                    "algorithm": a,
                    "case": c,
                    "evaluations": r.get("evaluations"),
                    "failed": r.get("failed"),
                    "wall_seconds": r.get("wall_seconds"),
                    "seconds_per_evaluation": r.get("seconds_per_evaluation"),
                    "simulation_seconds_per_evaluation": r.get("simulation_seconds_per_evaluation"),
                    "overhead_pct": r.get("overhead_pct"),
                    "paper_seconds_per_iteration": paper.TABLE5_SECONDS_PER_ITERATION.get(a.upper()),
                    "paper_overhead_pct": paper.TABLE5_OVERHEAD_PCT.get(a.upper()),
                }
            )

    t6, t7 = [], []
    for c in cases:
        best = best_algorithm(results, c)
        if best is None or str(c) not in manual:
            continue
        cond = "turbulent" if c == 3 else "calm"
        o = runs[str(c)][best]["unseen"][cond]
        b = manual[str(c)]["unseen"][cond]
        vals_b = {"total": b["cost"], **b["terms"]}
        vals_o = {"total": o["cost"], **o["terms"]}
        terms = list(paper.TABLE6_TERMS) + [k for k in vals_b if k not in paper.TABLE6_TERMS]
        rows6 = []
        for k in terms:
            pb, po = paper.TABLE6_BASELINE.get(k), paper.TABLE6_OPTIMIZED.get(k)
            rows6.append(
                {
                    "term": k,
                    "baseline": vals_b.get(k),
                    "optimized": vals_o.get(k),
                    "change_pct": _change_pct(vals_o.get(k), vals_b.get(k)),
                    "paper_baseline": pb,
                    "paper_optimized": po,
                    "paper_change_pct": _change_pct(po, pb),
                }
            )
        head = {
            "case": c,
            "best_algorithm": best,
            "condition": cond,
            "mission": UNSEEN_MISSION,
            "seed": UNSEEN_SEED,
        }
        t6.append({**head, "rows": rows6})
        rows7 = []
        for label, key, pkey, unit in paper.TABLE7_INDICATORS:
            pb, po = paper.TABLE7_BASELINE[pkey], paper.TABLE7_OPTIMIZED[pkey]
            diff = (lambda new, old: new - old) if unit == "dB" else _change_pct
            rows7.append(
                {
                    "indicator": label,
                    "key": key,
                    "unit": unit,
                    "baseline": b[key],
                    "optimized": o[key],
                    "change": diff(o[key], b[key]),
                    "paper_baseline": pb,
                    "paper_optimized": po,
                    "paper_change": diff(po, pb),
                }
            )
        t7.append({**head, "rows": rows7})
    return {
        "cases": cases,
        "algorithms": algos,
        "table4": {"source": paper.TABLE4_SOURCE, "rows": t4_rows, "manual": t4_manual, "notes": notes},
        "table5": {
            "source": paper.TABLE5_SOURCE,
            "single_simulation_s": paper.TABLE5_SINGLE_SIMULATION_S,
            "rows": t5_rows,
        },
        "table6": {"source": paper.TABLE6_SOURCE, "cases": t6},
        "table7": {"source": paper.TABLE7_SOURCE, "cases": t7},
    }


def _f(v: float | None, fmt: str = "8.1f") -> str:
    width = int(fmt.split(".")[0] or 0)
    return format(v, fmt) if v is not None else "-".rjust(width)


def _p(v: float | None, unit: str = "%") -> str:
    return "-" if v is None else f"{v:+.1f}%" if unit == "%" else f"{v:+.2f}dB"


def format_tables(tables: dict[str, Any]) -> str:
    """The tables as text: ours, then ``[paper]``, per case."""
    cases = tables["cases"]
    out = []
    t4 = tables["table4"]
    out.append(
        f"Table 4: best training cost (training_composite); [paper] beside ours; then the same "
        f"gains on {UNSEEN_MISSION} (calm / turbulent seed 0).  Paper: {t4['source']}"
    )
    head = f"{'algorithm':9s}"
    for c in cases:
        head += f" | c{c} ours  [paper]   unseen" + ("  unseenT" if c == 3 else "")
    out.append(head)

    def cells(cell: dict[str, Any], c: int, evals: bool) -> str:
        s = f" | {_f(cell['ours'])} {_f(cell['paper'])} {_f(cell['unseen'].get('calm'))}"
        return s + (f" {_f(cell['unseen'].get('turbulent'))}" if c == 3 else "")

    for row in t4["rows"]:
        out.append(f"{row['algorithm']:9s}" + "".join(cells(row["cases"][str(c)], c, True) for c in cases))
    if t4["manual"]:
        out.append(
            f"{'manual':9s}"
            + "".join(cells(t4["manual"][str(c)], c, False) for c in cases if str(c) in t4["manual"])
        )
    out += [f"  NOTE: {n}" for n in t4["notes"]]

    t5 = tables["table5"]
    out.append("")
    out.append(
        f"Table 5: seconds per evaluation (active wall time / evaluations), of it simulating, and "
        f"the overhead beyond simulation; paper: s/iteration with a {t5['single_simulation_s']:g} s "
        f"simulation.  Paper: {t5['source']}"
    )
    out.append(
        f"{'algorithm':9s} {'case':>4s} {'evals':>6s} {'failed':>6s} {'s/eval':>8s} {'sim s/eval':>10s} "
        f"{'overhead':>9s} | {'paper s/it':>10s} {'paper ovh':>9s}"
    )
    for r in t5["rows"]:
        ovh = "-" if r["overhead_pct"] is None else f"{r['overhead_pct']:.1f}%"
        povh = "-" if r["paper_overhead_pct"] is None else f"{r['paper_overhead_pct']:.1f}%"
        out.append(
            f"{r['algorithm']:9s} {r['case']:4d} {r['evaluations'] or 0:6d} {r['failed'] or 0:6d} "
            f"{_f(r['seconds_per_evaluation'], '8.4f')} "
            f"{_f(r['simulation_seconds_per_evaluation'], '10.4f')} "
            f"{ovh:>9s} | {_f(r['paper_seconds_per_iteration'], '10.2f')} {povh:>9s}"
        )

    for t6, t7 in zip(tables["table6"]["cases"], tables["table7"]["cases"], strict=True):
        best, c = t6["best_algorithm"], t6["case"]
        cond = "turbulence seed 0" if t6["condition"] == "turbulent" else "no turbulence"
        out.append("")
        out.append(
            f"Table 6 ({CASE_LABEL.get(c, f'case {c}')}): best = {best} vs manual on {t6['mission']}, "
            f"{cond}; paper = GWO, case 3.  Paper: {tables['table6']['source']}"
        )
        out.append(
            f"{'term':22s} {'manual':>8s} {best:>8s} {'change':>8s} | {'paper base':>10s} "
            f"{'paper opt':>9s} {'change':>7s}"
        )
        for r in t6["rows"]:
            out.append(
                f"{r['term']:22s} {_f(r['baseline'], '8.2f')} {_f(r['optimized'], '8.2f')} "
                f"{_p(r['change_pct']):>8s} | {_f(r['paper_baseline'], '10.2f')} "
                f"{_f(r['paper_optimized'], '9.2f')} {_p(r['paper_change_pct']):>7s}"
            )
        out.append(
            f"Table 7 ({CASE_LABEL.get(c, f'case {c}')}, {best}).  Paper: {tables['table7']['source']}"
        )
        out.append(
            f"{'indicator':26s} {'manual':>8s} {best:>8s} {'change':>8s} | {'paper base':>10s} "
            f"{'paper opt':>9s} {'change':>8s}"
        )
        for r in t7["rows"]:
            out.append(
                f"{r['indicator']:26s} {_f(r['baseline'], '8.2f')} {_f(r['optimized'], '8.2f')} "
                f"{_p(r['change'], r['unit']):>8s} | {_f(r['paper_baseline'], '10.2f')} "
                f"{_f(r['paper_optimized'], '9.2f')} {_p(r['paper_change'], r['unit']):>8s}"
            )
    return "\n".join(out)
