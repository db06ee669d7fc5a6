"""``hushtune transfer``: fly gain sets under both physics presets and report how far they transfer.

Examples::

    hushtune transfer                                   # manual, manual-damped, companion-gwo
    hushtune transfer --gains manual --gains best=best.json --seeds 8 --json
    hushtune transfer --gains best-paper=p.json --gains best-realistic=r.json   # with regrets

Each ``--gains`` is ``[LABEL=]SOURCE`` with SOURCE as in ``evaluate --gains`` (a named set, a
JSON file, inline JSON or 15 numbers; stored controllers and studies need ``evaluate``). Each set
flies both presets on both missions over ``--seeds`` turbulence seeds (``services.transfer``):
mean costs, ranks, the Spearman rank correlation and, when the labels ``best-paper`` and
``best-realistic`` are given, the regrets of flying one preset's best under the other.
``benchmarks/transfer.py`` runs the tuning too.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from services.cli import CliError
from services.cli._args import int_in

DEFAULT_PANEL = ("manual", "manual-damped", "companion-gwo")


def register(subparsers: Any) -> None:
    """Add the ``transfer`` sub-command."""
    p = subparsers.add_parser(
        "transfer", help="fly gain sets under the paper and the realistic physics; regret and rank",
        description="Fly each gain set under both physics presets (both missions, turbulence seeds) and "
                    "report mean costs, ranks, the Spearman rank correlation and, for the labels "
                    "best-paper and best-realistic, the regrets.")
    p.add_argument("--gains", action="append", metavar="[LABEL=]SOURCE",
                   help="a gain set (repeatable): manual | manual-damped | companion-gwo | ziegler-nichols | "
                        "a JSON file | inline JSON | 15 comma-separated numbers (default: the named sets)")
    p.add_argument("--seeds", type=int_in(1, 64), default=4, help="turbulence seeds per mission (default 4)")
    p.add_argument("--w20-knots", type=float, default=30.0,
                   help="turbulence W20 [kt] for both presets (default 30: MIL-F-8785C moderate; 0: off)")
    p.add_argument("--wind", type=float, default=5.0,
                   help="the realistic preset's mean wind at 6 m [m/s] (default 5)")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.set_defaults(func=handler)


def _panel(items: list[str]) -> dict[str, Any]:
    from services.cli import _gains
    from services.cli.evaluate import _parse_gains

    panel: dict[str, Any] = {}
    for item in items:
        label, sep, source = item.partition("=")
        if not sep or label.strip().startswith(("{", "[")):
            label, source = item, item
        label = label.strip()
        if not label:
            raise CliError(f"--gains: {item!r} has an empty label")
        if label in panel:
            raise CliError(f"--gains: label {label!r} given twice")
        panel[label] = _parse_gains(_gains.parse_source(source, "--gains"))
    if len(panel) < 2:
        raise CliError("--gains: give at least two gain sets to compare")
    return panel


def handler(args: argparse.Namespace) -> int:
    """Fly the panel and print the report."""
    import math

    from services.cli._common import announce_compile
    from services.transfer import Conditions, report

    if not (math.isfinite(args.w20_knots) and 0.0 <= args.w20_knots <= 100.0):
        raise CliError("--w20-knots: must be in [0, 100] kt")
    if not (math.isfinite(args.wind) and 0.0 <= args.wind <= 30.0):
        raise CliError("--wind: must be in [0, 30] m/s")
    panel = _panel(args.gains or list(DEFAULT_PANEL))
    cond = Conditions(seeds=tuple(range(args.seeds)), w20_knots=args.w20_knots, wind_speed_6m_m_s=args.wind)
    announce_compile()
    out = report(panel, cond)
    if args.json:
        print(json.dumps(out, indent=1))
        return 0
    print(f"{'gain set':24s} {'paper':>10s} {'rank':>4s} {'realistic':>10s} {'rank':>4s}")
    for name, row in out["panel"].items():
        print(f"{name:24s} {row['cost_paper']:10.1f} {row['rank_paper']:4d} "
              f"{row['cost_realistic']:10.1f} {row['rank_realistic']:4d}")
    print(f"spearman rank correlation {out['spearman_rank']:.3f}")
    for key in ("regret_paper_to_realistic", "regret_realistic_to_paper"):
        if key in out:
            print(f"{key.replace('_', ' ')} {out[key]:.1f}")
    return 0
