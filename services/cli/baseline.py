"""``hushtune baseline ziegler-nichols``: the automated Ziegler-Nichols baseline (paper Section 3.1).

Examples::

    hushtune baseline ziegler-nichols
    hushtune baseline ziegler-nichols --json --hold manual
    hushtune baseline ziegler-nichols --save          # store as controller "ziegler-nichols"

``--save`` stores the gains as the controller a ``"ziegler-nichols"`` warm start uses, so studies
never run the procedure themselves (only ``--hold tuned``, the default, may be saved: it is the
procedure a warm start means).
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from services.cli import CliError
from services.cli._args import int_in, text
from services.cli._common import add_db_argument, open_database, settings_for
from services.cli._scenario import add_physics_argument


def register(subparsers: Any) -> None:
    """Add the ``baseline`` sub-command (with ``ziegler-nichols``)."""
    p = subparsers.add_parser("baseline", help="baseline controllers (automated Ziegler-Nichols)",
                              description="Compute a baseline gain set on the simulator.")
    sub = p.add_subparsers(dest="baseline", metavar="METHOD")
    zn = sub.add_parser("ziegler-nichols", help="ultimate-gain Ziegler-Nichols per loop, inner to outer",
                        description="Per loop (Ki = Kd = 0) find the ultimate gain K_u and period T_u "
                                    "from simulated step responses, apply Kp = 0.6 K_u, Ti = T_u/2, "
                                    "Td = T_u/8, and report the cost next to the manual gains'.")
    zn.add_argument("--hold", choices=("tuned", "manual"), default="tuned",
                    help="gains of the other loops while one is tested: already-tuned inner loops use their "
                         "new gains (tuned, default) or everything else stays manual")
    zn.add_argument("--bisections", type=int_in(0, 40), default=10,
                    help="bisection steps per loop, 0 to 40 (default 10)")
    zn.add_argument("--mission", default="training_composite", type=text(200),
                    help="mission for the cost (default training_composite)")
    add_physics_argument(zn)
    zn.add_argument("--json", action="store_true", help="print JSON")
    zn.add_argument("--save", action="store_true",
                    help='store the gains as controller "ziegler-nichols" (source ziegler-nichols), the one '
                         'a "ziegler-nichols" warm start uses')
    add_db_argument(zn)
    zn.set_defaults(func=handler)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def handler(args: argparse.Namespace) -> int:
    import numpy as np

    from services.baseline.ziegler_nichols import ziegler_nichols
    from sim.engine import evaluate
    from sim.gains import named_gains
    from sim.params import Scenario

    physics = args.physics or "paper"
    if args.save and (args.hold != "tuned" or args.bisections != 10 or physics != "paper"):
        raise CliError(
            "--save stores the default procedure only (--hold tuned, --bisections 10, --physics paper)"
        )
    store = open_database(settings_for(args).database_url, create_if_blank=True) if args.save else None
    try:
        scenario = Scenario.default(mission=args.mission, physics=physics)
    except (ValueError, KeyError) as exc:
        raise CliError(f"--mission: {exc}") from None
    try:
        result = ziegler_nichols(hold=args.hold, bisections=args.bisections, physics=physics)
    except RuntimeError as exc:
        raise CliError(str(exc)) from None
    manual = named_gains("manual")
    zn_ev, man_ev = evaluate(np.stack([result.gains, manual]), scenario, [0, 0])
    out = result.to_dict()
    out["mission"] = args.mission
    out["physics"] = physics
    out["cost"] = {"ziegler_nichols": zn_ev.cost, "manual": man_ev.cost}
    out["abort_reason"] = {"ziegler_nichols": zn_ev.abort_reason, "manual": man_ev.abort_reason}
    out["terms"] = {"ziegler_nichols": zn_ev.terms, "manual": man_ev.terms}
    if store is not None:
        from services.catalog import save_ziegler_nichols

        with store.transaction(write=True) as s:
            row = save_ziegler_nichols(s, [float(g) for g in result.gains])
            out["controller"] = {"id": row.id, "name": row.name, "source": row.source}
        store.dispose()
    if args.json:
        print(json.dumps(out, indent=1))
        return 0
    print(f"automated Ziegler-Nichols (hold={args.hold}), loops inner to outer")
    head = ("loop", "K_u", "T_u [s]", "ratio", "Kp", "Ki", "Kd", "sims")
    print(f"{head[0]:5s} " + " ".join(f"{h:>10s}" for h in head[1:]))
    for name, r in out["loops"].items():
        print(f"{name:5s} {r['K_u']:10.4g} {r['T_u_s']:10.4g} {r['amplitude_ratio']:10.3f} {r['kp']:10.4g} "
              f"{r['ki']:10.4g} {r['kd']:10.4g} {r['simulations']:10d}")
    print(f"cost on {args.mission}: ziegler-nichols {zn_ev.cost:.2f}"
          f"{' (' + zn_ev.abort_reason + ')' if zn_ev.abort_reason else ''}, manual {man_ev.cost:.2f}")
    if "controller" in out:
        print(f"saved as controller {out['controller']['id']} ({out['controller']['name']!r})")
    return 0
