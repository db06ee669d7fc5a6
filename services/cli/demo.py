"""`hushtune demo` (`make demo`): a real study on the embedded default (SQLite + local pool, no servers).

It prints the rotor model's hover point, then runs a GWO study on the paper's
composite training mission, warm-started from the manual Ziegler-Nichols gains,
and prints the baseline's and the best controller's cost decomposition side by
side (the table `hushtune tune` prints at the end).

The study lives in its own SQLite file (``hushtune-demo.db`` in the working
directory, or ``HUSHTUNE_DEMO_DB``). Each run starts that file afresh, so the
demo never touches the default database ``hushtune.db``.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

DEMO_EVALUATIONS = 3000
"""30 wolves x 100 generations: under a minute on two cores (about 70 evaluations/s)."""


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
    p = subparsers.add_parser("demo", help="run the demo study on the embedded default (SQLite, local pool)")
    p.set_defaults(func=lambda _args: run_demo())


def run_demo() -> int:
    """Run the demo study and return the CLI's exit code."""
    from services.cli import CliError
    from services.cli import main as cli_main

    db_path = Path(os.environ.get("HUSHTUNE_DEMO_DB", "hushtune-demo.db")).resolve()
    for suffix in ("", "-wal", "-shm"):
        Path(f"{db_path}{suffix}").unlink(missing_ok=True)
    print("hushtune demo: GWO on training_composite, warm start = manual gains, embedded SQLite + local pool")
    from sim.compile import ALL_KERNELS, announce_compile, compile_all

    if announce_compile(ALL_KERNELS):
        compile_all()  # here, once, in one process: the rotor report and the study's pool then load it
    _rotor_summary()
    raw = os.environ.get("HUSHTUNE_DEMO_EVALS", str(DEMO_EVALUATIONS))
    if not (raw.strip().isascii() and raw.strip().isdigit() and 1 <= int(raw) <= 1_000_000):
        raise CliError(f"HUSHTUNE_DEMO_EVALS: must be an integer in [1, 1000000], got {raw!r}")
    evaluations = int(raw)
    started = time.perf_counter()
    code = cli_main(
        [
            "tune",
            "--name", "demo-gwo",
            "--algorithm", "gwo",
            "--mission", "training_composite",
            "--warm-start", "manual",
            "--max-evals", str(evaluations),
            "--seed", "0",
            "--db", f"sqlite:///{db_path}",
        ]
    )
    print(f"demo finished in {time.perf_counter() - started:.1f} s; study stored in {db_path}")
    return code
