"""``hushtune tune``: run one study to its end, embedded by default (SQLite + local pool).

Example::

    hushtune tune --algorithm gwo --mission training_composite --warm-start manual --max-evals 300

The study is created in the database (a new SQLite file is migrated on the
spot) and driven in this process. Ctrl-C (SIGINT, exit 130) or SIGTERM (exit 0)
pauses it cleanly within the grace period (``services.cli._signals``): in-flight trials
are re-run on resume with the same numbers and seeds, the lease is released and the pool
stopped. Running the same command again resumes the same study and finishes it. A
finished study is not re-run: the command prints its result.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
from pathlib import Path
from typing import Any

from services.cli import CliError, _args, _gains
from services.cli._common import (
    add_db_argument,
    announce_compile,
    open_database,
    settings_for,
    status_text,
)
from services.cli._drive import ProgressBar, drive_until_done, foreground_scheduler
from services.cli._scenario import add_scenario_arguments, scenario_fields
from services.cli._signals import Shutdown, add_grace_argument, grace_seconds
from services.gains import named


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "tune",
        help="run a study to its end (embedded: SQLite + local process pool)",
        description="Run a study to its end (embedded: SQLite + local process pool). Ctrl-C (exit 130) "
        "or SIGTERM (exit 0) pauses it within the grace period (--grace): the lease is released and "
        "the pool stopped; the same command resumes it. A second signal, or the grace running out, "
        "exits at once with status 1 (the study still resumes exactly).",
    )
    p.add_argument(
        "--resume",
        metavar="ID",
        type=_args.row_id,
        help="continue study ID (queued, paused, or running under an expired lease) in this process; "
        "takes no study-defining option",
    )
    first = len(p._actions)
    p.add_argument(
        "--spec", metavar="FILE", help="a StudySpec JSON file (other study options are then ignored)"
    )
    p.add_argument("--name", type=_args.text(200), help="study name (default: derived from the options)")
    p.add_argument(
        "--algorithm",
        default="gwo",
        help="random, ga, pso, gwo, bo, cmaes, sac, td3, or with --objectives nsga2, smsemoa, parego "
        "(default gwo)",
    )
    p.add_argument(
        "--objectives",
        metavar="NAME,NAME[,...]",
        type=_args.text(500),
        help="2 to 4 quantities to minimize as a Pareto front instead of Eq. 17's sum, e.g. "
        "mission_time_s,energy_j,mean_swl_db (prefix max: to maximize); needs a multi-objective algorithm",
    )
    p.add_argument(
        "--settings",
        metavar="JSON",
        help="algorithm settings as JSON or a JSON file, e.g. '{\"population\": 20}'",
    )
    p.add_argument(
        "--warm-start",
        default="manual",
        type=_args.text(1000),
        help="manual (default) | " + _gains.SYNTAX.removeprefix("manual | ") + " | none",
    )
    p.add_argument(
        "--box", default="bounded", choices=["bounded", "wide"], help="search box (default bounded)"
    )
    # Spec fields are parsed by type here and range-checked by parse_spec (the REST path); its
    # FieldError is printed with the option that set the field (``_scenario.flag_message``).
    p.add_argument("--max-evals", type=int, help="evaluation budget")
    p.add_argument("--max-seconds", type=float, help="active wall-time budget [s], summed across restarts")
    p.add_argument("--target-cost", type=float, help="stop when the best cost reaches this")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--batch-size", type=int, help="candidates per generation (default: population or 8)")
    add_scenario_arguments(p)
    # The options that define a study, with their defaults: `--resume` takes the stored study as it is.
    study_options = {a.dest: (a.option_strings[0], a.default) for a in p._actions[first:]}
    add_db_argument(p)
    p.add_argument("--executor", choices=["local", "celery"], help="default: HUSHTUNE_EXECUTOR or local")
    p.add_argument("--workers", type=_args.workers, help="local pool size (default: one per core)")
    p.add_argument("--chunk-size", type=_args.chunk_size, help="candidates per task")
    p.add_argument("--json", action="store_true", help="print the result as JSON (no progress bar)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_grace_argument(p)
    p.set_defaults(func=handle, study_options=study_options)


def build_spec(args: argparse.Namespace) -> Any:
    """The `StudySpec` the options describe; raises CliError or FieldError on bad input."""
    from services.studies.spec import parse_spec

    if args.spec:
        data = _args.read_json_file(args.spec, "--spec")
    else:
        budget: dict[str, Any] = {}
        if args.max_evals is not None:
            budget["max_evaluations"] = args.max_evals
        if args.max_seconds is not None:
            budget["max_active_seconds"] = args.max_seconds
        if args.target_cost is not None:
            budget["target_cost"] = args.target_cost
        if not budget:
            budget["max_evaluations"] = 300
        data = {
            "name": args.name or _default_name(args),
            "algorithm": args.algorithm,
            "settings": _args.json_or_file(args.settings, "--settings") if args.settings else {},
            "search_box": args.box,
            "warm_start": _warm_start(args),
            **scenario_fields(args),
            "budget": budget,
            "seed": args.seed,
        }
        if args.batch_size is not None:
            data["batch_size"] = args.batch_size
        if args.objectives is not None:
            data["objectives"] = _objectives(args.objectives)
    return parse_spec(data)  # a FieldError prints as one line naming the field (exit 2)


def _objectives(text: str) -> list[dict[str, str]]:
    """``--objectives a,max:b`` as the spec's ``[{"name": "a"}, {"name": "b", "direction": "maximize"}]``."""
    out = []
    for part in (p.strip() for p in text.split(",")):
        direction = "maximize" if part.startswith("max:") else "minimize"
        out.append({"name": part.removeprefix("max:").removeprefix("min:"), "direction": direction})
    return out


def check_offline(spec: Any) -> None:
    """Every check of the spec that needs no database, run before the database is opened.

    The scenario, the warm start and the optimizer settings are resolved by the same functions
    ``create_study`` calls; only what names a stored row (a stored mission, a controller, the
    Ziegler-Nichols gains) waits for the database. So a typo never creates a database file, let
    alone a study.
    """
    from services.studies.resolve import build_scenario, resolve_warm_start
    from services.studies.scenario_sets import build_scenario_set, names_stored_mission
    from services.studies.service import check_optimizer
    from sim.missions import MISSION_NAMES

    if not isinstance(spec.mission, str) or spec.mission in MISSION_NAMES:
        build_scenario(spec)
        if not names_stored_mission(spec):
            build_scenario_set(spec)
    ws = spec.warm_start
    # A ControllerRef or ziegler-nichols names a stored row.
    stored = ws == "ziegler-nichols" or not (ws is None or isinstance(ws, str | list | dict))
    # A stored warm start is checked with the real gains by create_study; settings do not depend on it.
    check_optimizer(spec, None if stored else resolve_warm_start(spec))


def _default_name(args: argparse.Namespace) -> str:
    mission = args.mission or "training_composite"
    mission = Path(mission).stem if mission.endswith(".json") else mission
    physics = "-realistic" if getattr(args, "physics", None) == "realistic" else ""
    warm = args.warm_start.replace(",", "_")[:40]
    return f"{args.algorithm}-{mission}{physics}-{warm}-seed{args.seed}"[:200]


def _warm_start(args: argparse.Namespace) -> Any:
    """The spec's ``warm_start`` from ``--warm-start`` (``services.cli._gains``, as ``evaluate --gains``).

    ``study:ID`` is read here (its best trial's gains become the spec's 15 numbers); a named set
    and ``controller:REF`` stay references that ``create_study`` resolves.
    """
    text = args.warm_start
    if text.strip().lower() in ("none", "null"):
        return None
    source = _gains.parse_source(text, "--warm-start")
    if source.kind == "name":
        return source.value
    if source.kind == "controller":
        return {"controller": source.value}
    if source.kind == "study":
        store = open_database(settings_for(args).database_url)
        try:
            return _gains.stored_gains(source, store, "--warm-start")
        finally:
            store.dispose()
    return source.value


def handle(args: argparse.Namespace) -> int:
    from hushtune.names import FINAL_STUDY_STATUSES, StudyStatus
    from services.catalog import prepare_warm_starts
    from services.executors import make_executor
    from services.store import StoreError
    from services.studies.scheduler import Driven
    from services.studies.service import create_study, find_resumable, resume_study

    if args.resume is not None:
        _refuse_study_options(args)
        settings = settings_for(args, executor=args.executor, chunk_size=args.chunk_size)
        grace = grace_seconds(args)
        store = open_database(settings.database_url)  # a read first: a missing file is not created
        study_id, name, total = _resume_by_id(store, args.resume)
        resumed = True
    else:
        spec = build_spec(args)
        check_offline(spec)
        settings = settings_for(args, executor=args.executor, chunk_size=args.chunk_size)
        grace = grace_seconds(args)
        store = open_database(settings.database_url, create_if_blank=True)
        try:
            prepare_warm_starts(store, [spec])  # e.g. Ziegler-Nichols: computed once, outside the write below
            with store.transaction(write=True) as s:
                study = find_resumable(s, spec)
                resumed = study is not None
                if study is None:
                    study = create_study(s, spec, check_settings=True)
                elif study.status == StudyStatus.PAUSED:
                    resume_study(s, study.id)
                study_id, status = study.id, study.status
        except StoreError as exc:
            raise CliError(str(exc)) from None
        if status in FINAL_STUDY_STATUSES:
            _report(store, study_id, args, note=f"study {study_id} already {status}")
            return 0 if status == StudyStatus.COMPLETED else 1
        name, total = spec.name, spec.budget.max_evaluations
    if resumed and not args.json:
        print(f"resuming study {study_id} ({name})", file=sys.stderr)
    announce_compile(settings)
    executor = make_executor(settings, workers=args.workers)
    bar = ProgressBar(total, enabled=not (args.json or args.no_progress))
    scheduler = foreground_scheduler(store, executor, settings, on_progress=bar.update)
    shutdown = Shutdown(grace, scheduler.stop, on_force=getattr(executor, "kill", None)).install()

    def on_wait() -> None:
        if not args.json:
            print("waiting for the previous run's lease to expire...", file=sys.stderr)

    try:
        outcome = drive_until_done(store, scheduler, study_id, on_wait)
    finally:
        bar.close()
        executor.close()
        shutdown.restore()
    stopped = outcome == Driven.NOT_ACQUIRED and scheduler.stop_event.is_set()
    if outcome in (Driven.STOPPED, Driven.PAUSED) or stopped:
        print(
            f"study {study_id} paused; run the same command again (or `hushtune tune --resume {study_id}`) "
            "to resume",
            file=sys.stderr,
        )
        # Ctrl-C keeps the shell's convention (130); SIGTERM is a service manager's normal stop (0).
        return 0 if shutdown.signum == signal.SIGTERM else 130
    _report(store, study_id, args)
    return 0 if outcome == Driven.COMPLETED else 1


def _refuse_study_options(args: argparse.Namespace) -> None:
    """``--resume`` continues the stored study as it is: an option that would define another is refused."""
    given = [flag for dest, (flag, default) in args.study_options.items() if getattr(args, dest) != default]
    if given:
        raise CliError(f"--resume: takes the stored study as it is; drop {', '.join(given)}")


def _resume_by_id(store: Any, study_id: int) -> tuple[int, str, int | None]:
    """Queue study ``study_id`` again if paused; its id, name and evaluation budget.

    Raises StudyNotFound (unknown id) or CliError (a finished study: nothing is left to run).
    """
    from hushtune.names import FINAL_STUDY_STATUSES, StudyStatus
    from services.store import StoreError
    from services.studies.service import get_study, resume_study

    try:
        with store.transaction(write=True) as s:
            study = get_study(s, study_id)  # StudyNotFound: "study N not found", exit 2
            if study.status in FINAL_STUDY_STATUSES:
                raise CliError(
                    f"--resume: study {study_id} is {study.status}; nothing is left to run "
                    f"(`hushtune studies show {study_id}` prints its result)"
                )
            if study.status == StudyStatus.PAUSED:
                resume_study(s, study_id)
            return study.id, study.name, study.max_evaluations
    except StoreError as exc:
        raise CliError(str(exc)) from None


def report_data(store: Any, study_id: int) -> dict[str, Any]:
    """What ``hushtune tune`` prints about a study: ``services.studies.results``, as JSON-able data.

    The best and the baseline are the same numbers as ``GET /studies/{id}/best``: the stored
    baseline (``studies.baseline``), or None with ``baseline_note`` until it is evaluated.
    """
    from hushtune.names import TERM_NAMES
    from services.store import queries
    from services.studies.results import NoCompletedTrial, best_against_baseline, study_progress

    with store.transaction() as s:
        study = queries.get_study(s, study_id)
        assert study is not None
        progress = study_progress(study)
        try:
            best = best_against_baseline(s, study_id)
        except NoCompletedTrial:
            best = None
    terms = {c.term: c for c in best.terms} if best is not None else {}
    base = best.baseline if best is not None else None
    return {
        "study_id": study.id,
        "name": study.name,
        "algorithm": study.algorithm,
        "status": study.status,
        "stop_reason": study.stop_reason,
        "error": study.error,
        "evaluations": progress.evaluations_done,
        "simulations": progress.simulations,
        "failed": progress.evaluations_failed,
        "active_seconds": round(progress.active_seconds, 3),
        "evals_per_s": round(progress.evaluations_per_s or 0.0, 3),
        "best_cost": None if best is None else best.cost,
        "best_trial": None if best is None else best.trial_number,
        "best_gains": None if best is None else named(best.gains),
        "best_terms": None if best is None else {n: terms[n].best for n in TERM_NAMES},
        "baseline": None if base is None else base.source,
        "baseline_seed": None if base is None else base.seed,
        "baseline_status": None if best is None else best.baseline_status,
        "baseline_note": None if best is None else best.baseline_note,
        "baseline_cost": None if best is None else terms["total"].baseline,
        "baseline_terms": None if base is None else {n: terms[n].baseline for n in TERM_NAMES},
        "best_controller_id": study.best_controller_id,
        "heldout": None if study.heldout is None else study.heldout.get("summary"),
    }


def _report(store: Any, study_id: int, args: argparse.Namespace, note: str | None = None) -> None:
    from hushtune.names import TERM_NAMES

    result = report_data(store, study_id)
    if args.json:
        print(json.dumps(result, indent=2))
        return
    if note:
        print(note)
    print(
        f"study {result['study_id']} {result['name']!r}: "
        f"{status_text(result['status'], result['stop_reason'], result['error'])}, "
        f"{result['evaluations']} evaluations ({result['failed']} failed) in {result['active_seconds']:.1f} s"
    )
    if result["best_cost"] is None:
        return
    if result["baseline_note"]:
        print(result["baseline_note"])
    label = "baseline" if result["baseline"] is None else f"baseline ({result['baseline']})"
    print(f"{'term':<22}{label:>22}{'best':>14}")
    rows = [("cost", result["baseline_cost"], result["best_cost"])]
    rows += [(n, (result["baseline_terms"] or {}).get(n), result["best_terms"][n]) for n in TERM_NAMES]
    for name, b, v in rows:
        bs = "-" if b is None else f"{b:.4f}"
        vs = "-" if v is None else f"{v:.4f}"
        print(f"{name:<22}{bs:>22}{vs:>14}")
    # JSON on one line: what `evaluate --gains` and `tune --warm-start` take back, inline or in a file.
    print("best gains: " + json.dumps(result["best_gains"]))
    if result["heldout"]:
        h = result["heldout"]
        print(f"held-out ({int(h['n'])} scenarios, best gains): mean {h['mean']:.4f}, "
              f"CVaR90 {h['cvar90']:.4f}, worst {h['worst']:.4f}")
