"""``hushtune worker``: a Celery worker of the simulation fleet (needs only the broker URL).

It drains on SIGTERM (Celery's warm shutdown: running batches finish and are
acknowledged, nothing new is taken) and, with ``--max-runtime S``, sends
itself that SIGTERM after S seconds, which suits short-lived CI runners.
"""

from __future__ import annotations

import argparse
import os
import signal
import threading

from services.cli import _args


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("worker", help="run a Celery simulation worker")
    p.add_argument(
        "--broker",
        type=_args.broker_url,
        help="broker URL (default: HUSHTUNE_BROKER_URL or redis://127.0.0.1:6379/0)",
    )
    p.add_argument(
        "--concurrency", type=_args.workers, default=None, help="worker processes (default: one per core)"
    )
    p.add_argument("--max-runtime", type=_args.seconds, metavar="S", help="drain and exit after S seconds")
    p.add_argument("--hostname", type=_args.text(200), help="Celery node name (default celery@HOST-PID)")
    p.add_argument("--log-level", type=_args.log_level, default="INFO")
    p.set_defaults(func=handle)


def handle(args: argparse.Namespace) -> int:
    from services.cli import CliError

    if args.concurrency is not None and args.concurrency < 1:
        raise CliError("--concurrency must be >= 1")
    if args.max_runtime is not None and args.max_runtime <= 0:
        raise CliError("--max-runtime must be > 0")
    if args.broker:
        os.environ["HUSHTUNE_BROKER_URL"] = args.broker
    from worker.evaluate import pin_threads

    pin_threads(1)  # before numba loads: every pool process inherits one thread each
    from worker.app import QUEUE, make_app

    app = make_app(args.broker)
    if args.max_runtime is not None:
        timer = threading.Timer(args.max_runtime, lambda: os.kill(os.getpid(), signal.SIGTERM))
        timer.daemon = True
        timer.start()
    argv = [
        "worker",
        f"--loglevel={args.log_level}",
        f"--queues={QUEUE}",
        "--pool=prefork",
        f"--hostname={args.hostname or f'celery@%h-{os.getpid()}'}",
        "--without-gossip",
        "--without-mingle",
    ]
    if args.concurrency:
        argv.append(f"--concurrency={args.concurrency}")
    app.worker_main(argv)
    return 0
