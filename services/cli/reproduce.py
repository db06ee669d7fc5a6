"""``hushtune reproduce``: the paper's test cases as a campaign, then its Tables 4-7 beside ours.

Example::

    hushtune reproduce --quick              # gwo, pso, random on cases 2-3, a few minutes
    hushtune reproduce --algorithms gwo,bo --cases 1,2,3 --evals 600

One campaign of cases x algorithms is created through ``services.studies.campaigns`` (the path
of ``POST /campaigns``: case 1 wide box without warm start, case 2 bounded box warm-started from
the manual gains, case 3 the same with Dryden turbulence, common seeding; GWO on the paper's own
``a`` schedule, ``services.studies.campaigns.PAPER_SETTINGS``). Its studies are driven
to their end in this process by one ``Scheduler``, one after the other, on the local pool
(embedded) or, with ``--executor celery``, on the configured Celery workers. Ctrl-C (exit 130)
or SIGTERM (exit 0) pauses the study in flight (``services.cli._signals``); the same command on
the same database finds the campaign (by its name and stored arguments) and resumes it.

When every study has ended, the best gains of each study and the manual gains fly the unseen
mission (``unseen_test``, seed 0; for case 3 also with turbulence) and Tables 4-7 are built by
``services.studies.paper_tables``, with the paper's numbers (``services.studies.paper_values``)
beside ours. They are printed, stored in the campaign's ``spec["paper_tables"]`` (so
``GET /campaigns/{id}`` shows them and a rerun prints them without flying again), written to
``--out FILE`` as JSON, and printed as that JSON with ``--json``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import signal
import sys
from pathlib import Path
from typing import Any

from services.cli import CliError, _args
from services.cli._common import add_db_argument, open_database, settings_for
from services.cli._drive import ProgressBar, drive_until_done, foreground_scheduler
from services.cli._signals import Shutdown, add_grace_argument, grace_seconds

PAPER_ALGORITHMS = ("gwo", "pso", "ga", "bo", "sac", "td3")
"""The six algorithms of the paper's tables (``cmaes`` and ``random`` are hushtune's additions)."""
DEFAULT_EVALS = {
    "gwo": 1500,
    "pso": 1500,
    "ga": 1500,
    "cmaes": 1500,
    "random": 1500,
    "bo": 300,
    "sac": 600,
    "td3": 600,
}
"""Evaluations per study without ``--evals`` (``benchmarks/campaign.py``'s budgets). The paper ran
14 h per study at 15 s per simulation (about 3,000 evaluations), or 6,000 evaluations for case 1."""
QUICK: dict[str, Any] = {"algorithms": ("gwo", "pso", "random"), "cases": (2, 3), "evals": 360}
"""``--quick``: three algorithms, cases 2-3, 360 evaluations each (about 3 minutes on 2 cores)."""
MISSION = "training_composite"
MAX_EVALS = 100_000


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "reproduce",
        help="run the paper's test cases as a campaign and print Tables 4-7 beside the paper's",
        description="Run the paper's test cases 1-3 for the chosen algorithms as one campaign through "
        "the study service, then print and store Tables 4-7 with the paper's numbers beside ours. "
        "Ctrl-C pauses; the same command on the same database resumes the same campaign.",
    )
    p.add_argument(
        "--algorithms",
        metavar="LIST",
        help=f"comma list of random, ga, pso, gwo, bo, cmaes, sac, td3 "
        f"(default: the paper's {','.join(PAPER_ALGORITHMS)})",
    )
    p.add_argument("--cases", metavar="LIST", help="comma list of test cases 1, 2, 3 (default 1,2,3)")
    p.add_argument(
        "--evals",
        metavar="N",
        type=_args.int_in(1, MAX_EVALS),
        help="evaluations per study (default: 1500; bo 300; sac, td3 600)",
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help=f"a few-minute version: {','.join(QUICK['algorithms'])} on cases "
        f"{','.join(map(str, QUICK['cases']))}, {QUICK['evals']} evaluations each "
        "(--algorithms, --cases, --evals still override)",
    )
    p.add_argument(
        "--seed",
        type=_args.int_in(0, 2**31 - 1),
        default=0,
        help="study seed, also case 3's common gust seed (default 0)",
    )
    add_db_argument(p)
    p.add_argument("--executor", choices=["local", "celery"], help="default: HUSHTUNE_EXECUTOR or local")
    p.add_argument("--workers", type=_args.workers, help="local pool size (default: one per core)")
    p.add_argument("--chunk-size", type=_args.chunk_size, help="candidates per task")
    p.add_argument("--json", action="store_true", help="print the campaign's tables as JSON (no progress)")
    p.add_argument("--out", metavar="FILE", help="also write the tables as JSON to FILE")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    add_grace_argument(p)
    p.set_defaults(func=handle)


def _list(text: str | None, flag: str, default: Any, allowed: Any, convert: Any = str) -> list[Any]:
    """A comma list from ``flag``: every item in ``allowed``, none twice; ``default`` if not given."""
    if text is None:
        return list(default)
    items = [t.strip().lower() for t in text.split(",") if t.strip()]
    try:
        values = [convert(t) for t in items]
    except ValueError:
        values = [None]
    bad = [str(v) for v in values if v not in allowed]
    if not values or bad:
        raise CliError(f"{flag}: choose from {','.join(map(str, allowed))}, got {text!r}")
    if len(set(values)) != len(values):
        raise CliError(f"{flag}: {text!r} names an item twice")
    return values


def config_of(args: argparse.Namespace) -> dict[str, Any]:
    """What defines the campaign: algorithms, cases, evaluations per algorithm, seed, mission."""
    from services.optimizers import ALGORITHMS

    algos = _list(
        args.algorithms, "--algorithms", QUICK["algorithms"] if args.quick else PAPER_ALGORITHMS, ALGORITHMS
    )
    cases = _list(args.cases, "--cases", QUICK["cases"] if args.quick else (1, 2, 3), (1, 2, 3), int)
    n = args.evals if args.evals is not None else (QUICK["evals"] if args.quick else None)
    evals = {a: n if n is not None else DEFAULT_EVALS[a] for a in algos}
    return {
        "algorithms": algos,
        "cases": sorted(cases),
        "evals": evals,
        "seed": args.seed,
        "mission": MISSION,
    }


def campaign_name(config: dict[str, Any], quick: bool) -> str:
    """``reproduce[-quick]-<digest of the config>``: the same arguments give the same name."""
    digest = hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest()[:10]
    return f"reproduce{'-quick' if quick else ''}-{digest}"


def _find_or_create(store: Any, config: dict[str, Any], name: str) -> tuple[int, list[int], bool]:
    """The campaign of ``config`` (its id, study ids, and whether it existed), created if missing."""
    from sqlalchemy import select

    from services.catalog import prepare_warm_starts
    from services.store import StoreError
    from services.store.models import Campaign
    from services.studies import campaigns
    from services.studies.spec import Budget

    items: list[Any] = []
    for algo in config["algorithms"]:  # one budget per algorithm: expand takes one for all its studies
        items += campaigns.expand(
            name=name,
            cases=config["cases"],
            algorithms=[algo],
            mission=config["mission"],
            budget=Budget(max_evaluations=config["evals"][algo]),
            seed=config["seed"],
        )
    items.sort(key=lambda it: (int(it[0]), config["algorithms"].index(it[1].algorithm)))
    try:
        with store.transaction() as s:
            found = [
                c.id
                for c in s.scalars(select(Campaign).where(Campaign.name == name).order_by(Campaign.id))
                if (c.spec or {}).get("reproduce") == config
            ]
        if not found:
            prepare_warm_starts(store, [spec for _, spec in items])
            spec = {
                "name": name,
                "description": "",
                "algorithms": config["algorithms"],
                "cases": config["cases"],
                "mission": config["mission"],
                "budget": None,
                "seed": config["seed"],
                "reproduce": config,
            }
            with store.transaction(write=True) as s:
                c = campaigns.create_campaign(
                    s,
                    name=name,
                    description="hushtune reproduce: the paper's test cases, Tables 4-7",
                    spec=spec,
                    items=items,
                    owner_key_id=None,
                    explicit=False,
                )
                cid = c.id
        else:
            cid = found[-1]
        with store.transaction() as s:
            from services.store import queries

            ids = [row.id for row in queries.campaign_statuses(s, cid)]
    except StoreError as exc:
        raise CliError(str(exc)) from None
    return cid, ids, bool(found)


def _drive_all(store: Any, scheduler: Any, study_ids: list[int], quiet: bool, progress: bool) -> bool:
    """Drive every unfinished study of the campaign in turn; False when stopped by a signal."""
    from hushtune.names import FINAL_STUDY_STATUSES, StudyStatus
    from services.store import queries
    from services.studies.service import resume_study

    for sid in study_ids:
        with store.transaction(write=True) as s:
            study = queries.get_study(s, sid)
            if study is None or study.status in FINAL_STUDY_STATUSES:
                continue
            if study.status == StudyStatus.PAUSED:
                resume_study(s, sid)
            label, total = study.name.rsplit("-", 2)[-2:], study.max_evaluations
        bar = ProgressBar(total, enabled=progress, label=" ".join(label))
        scheduler.on_progress = bar.update

        def on_wait(sid: int = sid) -> None:
            if not quiet:
                print(f"study {sid}: waiting for the previous run's lease to expire...", file=sys.stderr)

        try:
            drive_until_done(store, scheduler, sid, on_wait)
        finally:
            bar.close()
        if scheduler.stop_event.is_set():
            return False
    return True


def collect(store: Any, campaign_id: int, config: dict[str, Any]) -> dict[str, Any]:
    """The campaign's results in ``paper_tables`` form, flying the unseen mission for each best.

    Per study: the best trial (``services.studies.results``), evaluations, active and simulation
    seconds (Table 5; ``overhead_pct`` is active time beyond simulation over simulation, None when
    several workers simulated in parallel, since simulation seconds are summed over them).
    The manual row is the studies' stored baseline (the manual gains on the training scenario).
    """
    from services.store import queries
    from services.studies.paper_tables import unseen_conditions, unseen_report
    from services.studies.results import NoCompletedTrial, best_against_baseline, stored_baseline
    from sim.gains import named_gains

    labels = {}
    with store.transaction() as s:
        c = queries.get_campaign(s, campaign_id)
        assert c is not None
        labels = dict((c.spec or {}).get("study_labels") or {})
        rows = []
        for st in queries.campaign_studies(s, campaign_id):
            try:
                found = best_against_baseline(s, st.id)
                best = (found.cost, found.gains)
            except NoCompletedTrial:
                best = None
            base = stored_baseline(st)
            rows.append(
                (
                    st.id,
                    int(labels.get(str(st.id), 0)),
                    st.algorithm,
                    st.status,
                    st.n_complete,
                    st.n_failed,
                    float(st.active_seconds or 0.0),
                    float(st.sim_seconds or 0.0),
                    best,
                    None if base is None else base.cost,
                )
            )
    manual_gains = list(named_gains("manual"))
    unseen_manual: dict[str, Any] = {}
    runs: dict[str, dict[str, Any]] = {}
    manual: dict[str, Any] = {}
    for sid, case, algo, status, n_ok, n_bad, active, simulated, best, base_cost in rows:
        n = n_ok + n_bad
        conds = unseen_conditions(case)
        for cond in conds:
            if cond not in unseen_manual:
                unseen_manual[cond] = unseen_report(manual_gains, cond == "turbulent")
        if base_cost is not None and str(case) not in manual:
            manual[str(case)] = {"train_cost": base_cost, "unseen": {k: unseen_manual[k] for k in conds}}
        spe = active / n if n else None
        sim_pe = simulated / n if n else None
        runs.setdefault(str(case), {})[algo] = {
            "study_id": sid,
            "status": status,
            "best_cost": None if best is None else best[0],
            "best_gains": None if best is None else best[1],
            "evaluations": n,
            "failed": n_bad,
            "wall_seconds": active,
            "seconds_per_evaluation": spe,
            "simulation_seconds_per_evaluation": sim_pe,
            # Simulation seconds are summed over the workers: beyond one worker they can exceed the
            # active time, and "time beyond simulation" is then not the optimizer's; left out.
            "overhead_pct": 100.0 * (active - simulated) / simulated if 0 < simulated <= active else None,
            "unseen": {} if best is None else {k: unseen_report(best[1], k == "turbulent") for k in conds},
        }
    return {"cases": config["cases"], "algorithms": config["algorithms"], "manual": manual, "runs": runs}


def _finite(value: Any) -> Any:
    """``value`` with every non-finite float as None: JSON (and PostgreSQL's JSON) has no inf or NaN."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value


def _store_tables(store: Any, campaign_id: int, data: dict[str, Any]) -> None:
    from services.store import queries

    with store.transaction(write=True) as s:
        c = queries.get_campaign(s, campaign_id)
        assert c is not None
        c.spec = {**(c.spec or {}), "paper_tables": data}  # a new dict, so the JSON column sees the change


def handle(args: argparse.Namespace) -> int:
    from hushtune.names import FINAL_STUDY_STATUSES
    from services.executors import make_executor
    from services.store import queries
    from services.studies import campaigns
    from services.studies.paper_tables import build_tables, format_tables

    config = config_of(args)
    name = campaign_name(config, args.quick)
    settings = settings_for(args, executor=args.executor, chunk_size=args.chunk_size)
    grace = grace_seconds(args)
    out = Path(args.out) if args.out else None
    if out is not None and not out.parent.is_dir():
        raise CliError(f"--out: directory {str(out.parent)!r} does not exist")
    store = open_database(settings.database_url, create_if_blank=True)
    campaign_id, study_ids, existed = _find_or_create(store, config, name)
    if not args.json:
        verb = "resuming" if existed else "created"
        print(
            f"{verb} campaign {campaign_id} ({name}): {len(config['cases'])} cases x "
            f"{len(config['algorithms'])} algorithms, studies {study_ids[0]}-{study_ids[-1]}",
            file=sys.stderr,
        )
    with store.transaction() as s:
        c = queries.get_campaign(s, campaign_id)
        stored = campaigns.stored_paper_tables(c) if c is not None else None
        unfinished = [
            r.id for r in queries.campaign_statuses(s, campaign_id) if r.status not in FINAL_STUDY_STATUSES
        ]
    if unfinished:
        stored = None
        executor = make_executor(settings, workers=args.workers)
        scheduler = foreground_scheduler(store, executor, settings)
        shutdown = Shutdown(grace, scheduler.stop, on_force=getattr(executor, "kill", None)).install()
        try:
            finished = _drive_all(
                store, scheduler, unfinished, args.json, progress=not (args.json or args.no_progress)
            )
        finally:
            executor.close()
            shutdown.restore()
        if not finished:
            print(f"campaign {campaign_id} paused; run the same command again to resume it", file=sys.stderr)
            return 0 if shutdown.signum == signal.SIGTERM else 130
    if stored is None:
        if not args.json:
            print(
                "flying the best controllers and the manual gains on the unseen mission...", file=sys.stderr
            )
        results = collect(store, campaign_id, config)
        stored = _finite(
            {
                "campaign_id": campaign_id,
                "name": name,
                "config": config,
                "results": results,
                "tables": build_tables(results),
            }
        )
        _store_tables(store, campaign_id, stored)
    if out is not None:
        out.write_text(json.dumps(stored, indent=1))
    if args.json:
        print(json.dumps(stored, indent=2))
    else:
        print(format_tables(stored["tables"]))
        print(
            f"\ncampaign {campaign_id}: tables stored in its spec (GET /api/v1/campaigns/{campaign_id})"
            + (f" and in {out}" if out is not None else "")
        )
    return 0
