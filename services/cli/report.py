"""``hushtune report``: an HTML page plus PNG figures of a study, a campaign or controllers.

Examples::

    hushtune report study:7 --out report/            # or just: hushtune report 7 --out report/
    hushtune report campaign:2 --out campaign-report/
    hushtune report controller:ziegler-nichols study:7 --mission unseen_test --out compare/
    hushtune report manual companion-gwo --mission examples/mission.json --out compare/

One ``study:ID`` (or a plain ID): its convergence, best against the stored baseline, gains, and
the baseline and best flown on the study's scenario (``--mission`` flies them elsewhere).
``campaign:ID``: Tables 4-5, each case's convergence and each study's best. Anything else, or
several refs: the gain sets (a controller, a study's best, a named set, a file, JSON) flown side
by side on ``--mission`` (default ``unseen_test``). The page, ``report.html``, embeds its figures,
so it can be sent alone; the same figures are written beside it as PNG files.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from services.cli import CliError, _args, _gains
from services.cli._common import add_db_argument, announce_compile, open_database, settings_for
from services.cli._scenario import mission_value

DEFAULT_MISSION = "unseen_test"


def _ref(value: str) -> tuple[str, Any]:
    """``study:ID`` | ID | ``campaign:ID`` | a gains source (checked later, with its message)."""
    text = value.strip()
    kind, sep, ref = text.partition(":")
    if text.isascii() and text.isdigit():
        kind, ref, sep = "study", text, ":"
    if sep and kind in ("study", "campaign"):
        try:
            return kind, _args.row_id(ref)
        except argparse.ArgumentTypeError as exc:
            raise argparse.ArgumentTypeError(f"{kind}:ID: the id {exc}") from None
    if not text:
        raise argparse.ArgumentTypeError("must not be empty")
    return "gains", text


def register(subparsers: Any) -> None:
    """Add the ``report`` sub-command."""
    p = subparsers.add_parser(
        "report",
        help="write an HTML report with figures of a study, campaign or controllers",
        description="Write report.html (figures embedded) and PNG figures (paper Figures 5-12 analogues).",
    )
    p.add_argument(
        "refs",
        nargs="+",
        type=_ref,
        metavar="REF",
        help="study:ID (or ID), campaign:ID, or gain sets to compare: controller:ID|NAME, "
        "study:ID, " + _gains.SYNTAX,
    )
    p.add_argument("--out", required=True, type=_args.text(4096), metavar="DIR", help="folder to write into")
    p.add_argument(
        "--mission",
        default=None,
        type=_args.text(100_000),
        help=f"mission to fly on: a name or a JSON file (a comparison's default: {DEFAULT_MISSION}; "
        "a study's: its own)",
    )
    p.add_argument("--turbulence", action="store_true", help="comparison: fly through Dryden turbulence")
    p.add_argument("--seed", type=_args.seed, default=0, help="comparison: the turbulence seed (default 0)")
    add_db_argument(p)
    p.set_defaults(func=handler)


def _gain_sets(refs: list[tuple[str, Any]], store: Any) -> list[tuple[str, list[float]]]:
    from services.cli.evaluate import _parse_gains

    out: list[tuple[str, list[float]]] = []
    for kind, value in refs:
        text = f"study:{value}" if kind == "study" else value
        source = _gains.parse_source(text, "REF")
        gains = _parse_gains(source, store)
        label = {
            "study": f"study {source.value} best",
            "controller": f"controller {source.value}",
            "name": str(source.value),
        }.get(source.kind, f"gains {len(out) + 1}")
        out.append((label, [float(g) for g in gains]))
    return out


def handler(args: argparse.Namespace) -> int:
    """Gather, draw and write the report; print where it is."""
    import services.report as report
    from services.report import build, data

    start = time.perf_counter()
    refs: list[tuple[str, Any]] = args.refs
    if any(k == "campaign" for k, _ in refs) and len(refs) > 1:
        raise CliError("REF: a campaign is reported alone; compare studies or controllers instead")
    mission = mission_value(args.mission) if args.mission is not None else None
    single = len(refs) == 1 and refs[0][0] in ("study", "campaign")
    needs_db = single or any(
        k == "study" or (k == "gains" and str(v).startswith(("controller:", "study:", "ziegler-nichols")))
        for k, v in refs
    )
    # Gain sources are parsed before the database is opened, so a malformed one is said first.
    for kind, value in refs:
        if kind == "gains":
            _gains.parse_source(value, "REF")
    store = open_database(settings_for(args).database_url) if needs_db else None
    try:
        announce_compile()
        if single and store is not None and refs[0][0] == "study":
            built = build.build_study(data.study_report(store, refs[0][1], mission))
        elif single and store is not None:
            built = build.build_campaign(data.campaign_report(store, refs[0][1]))
        else:
            sets = _gain_sets(refs, store)
            built = build.build_comparison(
                data.comparison_report(
                    store,
                    sets,
                    mission if mission is not None else DEFAULT_MISSION,
                    turbulence=args.turbulence,
                    seed=args.seed,
                )
            )
    finally:
        if store is not None:
            store.dispose()
    try:
        paths = report.write(built, Path(args.out))
    except OSError as exc:
        raise CliError(f"--out: cannot write {args.out}: {exc.strerror or exc}") from None
    print(
        f"wrote {paths[0]} and {len(paths) - 1} figures in {time.perf_counter() - start:.1f} s",
        file=sys.stderr,
    )
    print(paths[0])
    return 0
