"""`hushtune demo` (`make demo`): a real study on the default database (embedded: SQLite + local pool).

It prints the rotor model's hover point, then runs a GWO study on the paper's
composite training mission, warm-started from the manual Ziegler-Nichols gains,
and prints the baseline's and the best controller's cost decomposition side by
side (the table `hushtune tune` prints at the end), then the commands that look at it.

The study goes to the database every other command uses by default
(``HUSHTUNE_DATABASE_URL``, else ``sqlite:///./hushtune.db``), so ``hushtune studies list`` and
``hushtune serve`` find it. Each run is a new study (``demo-gwo``, ``demo-gwo-2``, ...); a demo
interrupted with Ctrl-C is resumed by the next ``make demo`` instead.
"""

from __future__ import annotations

import argparse
import os
import time

DEMO_EVALUATIONS = 3000
"""30 wolves x 100 generations: under a minute on two cores (about 70 evaluations/s)."""

DEMO_NAME = "demo-gwo"


def _rotor_summary() -> None:
    from sim.rotor.report import rotor_report

    report = rotor_report(n_check=50)
    smape = report["surrogate"]["fresh_points_smape_pct"]
    hover = report["hover_rpm"]
    print(
        f"rotor: hover at {hover['surrogate']:.0f} RPM (BEMT {hover['bemt']:.0f}); "
        f"surrogate vs BEMT SMAPE on fresh points T {smape['T']:.2f} %, Q {smape['Q']:.2f} %"
    )


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``hushtune demo``."""
    p = subparsers.add_parser(
        "demo", help="run the demo study on the default database (embedded: SQLite + local pool)"
    )
    p.set_defaults(func=lambda _args: run_demo())


def _study_name(url: str) -> str:
    """``demo-gwo`` for the first demo, the newest demo's name while it is unfinished, else the next free one.

    An unfinished demo keeps its name so ``tune`` resumes it (same name, same spec); a finished one
    is left as it is and the next run gets ``demo-gwo-N``.
    """
    from sqlalchemy import select

    from hushtune.names import FINAL_STUDY_STATUSES
    from services.cli._common import open_database, sqlite_file
    from services.store.models import Study

    path = sqlite_file(url)
    if path is not None and not path.exists():
        return DEMO_NAME
    store = open_database(url, create_if_blank=True)
    try:
        with store.transaction() as s:
            rows = list(
                s.execute(
                    select(Study.name, Study.status)
                    .where(Study.name.like(f"{DEMO_NAME}%"))
                    .order_by(Study.id.desc())
                )
            )
    finally:
        store.dispose()
    names = {name for name, _ in rows}
    if rows and rows[0][1] not in FINAL_STUDY_STATUSES:
        return str(rows[0][0])
    n = 1
    while (name := DEMO_NAME if n == 1 else f"{DEMO_NAME}-{n}") in names:
        n += 1
    return name


def _newest_study_id(url: str, name: str) -> int | None:
    from services.cli._common import open_database
    from services.store import queries

    store = open_database(url)
    try:
        with store.transaction() as s:
            rows = queries.find_studies_named(s, name, limit=1)
            return rows[0].id if rows else None
    finally:
        store.dispose()


def run_demo() -> int:
    """Run the demo study and return the CLI's exit code."""
    from api.settings import ApiSettings
    from services.cli import CliError
    from services.cli import main as cli_main
    from services.cli._common import base_settings, settings_for

    settings = settings_for(argparse.Namespace())
    url = settings.database_url
    raw = os.environ.get("HUSHTUNE_DEMO_EVALS", str(DEMO_EVALUATIONS))
    if not (raw.strip().isascii() and raw.strip().isdigit() and 1 <= int(raw) <= 1_000_000):
        raise CliError(f"HUSHTUNE_DEMO_EVALS: must be an integer in [1, 1000000], got {raw!r}")
    evaluations = int(raw)
    name = _study_name(url)
    print(
        f"hushtune demo: GWO on training_composite, warm start = manual gains, "
        f"study {name!r} in {url} (executor {settings.executor})"
    )
    from sim.compile import ALL_KERNELS, announce_compile, compile_all

    if announce_compile(ALL_KERNELS):
        compile_all()  # here, once, in one process: the rotor report and the study's pool then load it
    _rotor_summary()
    started = time.perf_counter()
    code = cli_main(
        [
            "tune",
            "--name", name,
            "--algorithm", "gwo",
            "--mission", "training_composite",
            "--warm-start", "manual",
            "--max-evals", str(evaluations),
            "--seed", "0",
        ]
    )
    print(f"demo finished in {time.perf_counter() - started:.1f} s")
    study_id = _newest_study_id(url, name)
    if study_id is not None:
        api = base_settings(ApiSettings)
        print(
            "\nlook at it (the same default database; set HUSHTUNE_DATABASE_URL or --db for another):\n"
            f"  hushtune studies list\n"
            f"  hushtune studies show {study_id}\n"
            f"  hushtune evaluate --scenario-of study:{study_id} --trial best   # fly its best again\n"
            f"  hushtune evaluate --gains study:{study_id} --mission unseen_test   # on an unseen mission\n"
            f"  hushtune serve            # then open http://{api.host}:{api.port}/dashboard"
        )
    return code
