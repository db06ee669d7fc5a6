"""Shutdown on signals (issue 13): SIGTERM to exit for each long-running command, orphans after SIGKILL.

Each command runs as a real process with a real study in progress (``hushtune tune`` and
``hushtune serve`` embedded on SQLite with a local pool of two; ``hushtune scheduler --executor
celery`` and ``hushtune worker`` on PostgreSQL + Redis), gets SIGTERM once the study has
progressed, and the time until the process has exited is measured (the default grace,
``HUSHTUNE_SHUTDOWN_GRACE_S`` unset, unless ``--grace``). Then ``tune`` and ``serve`` are
SIGKILLed (the parent only) mid-study, and their pool processes are counted until they are gone.

Figures (``benchmarks/results/shutdown.json``):

- ``sigterm_to_exit_s``: {serve, tune, scheduler, worker} -> median and max over ``--reps``,
  plus the exit codes seen (0 is a graceful stop; 1 would be the grace's watchdog);
- ``orphans_after_sigkill``: processes of the killed parents' trees still alive 5 s later (all runs);
- ``children_vanish_after_sigkill_s``: the slowest time for a killed parent's tree to be gone;
- ``grace_s``: the grace period in force.

Run: ``.venv/bin/python benchmarks/shutdown.py [--reps 3] [--grace S]`` (needs PostgreSQL and
Redis on 127.0.0.1 for scheduler and worker; they are skipped, and say so, if either is down).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

# This file is `benchmarks/shutdown.py`: drop its folder from the path so `import services` is the package.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results" / "shutdown.json"
REDIS_DB = os.environ.get("HUSHTUNE_TEST_REDIS_DB", "3")
BIG = 100_000
"""An evaluation budget no run reaches: the study is always in progress when the signal comes."""


def _env(grace: float | None) -> dict[str, str]:
    from services.studies.testing import python_env

    env = python_env(HUSHTUNE_POLL_INTERVAL_S="0.2")
    env.pop("HUSHTUNE_SHUTDOWN_GRACE_S", None)
    if grace is not None:
        env["HUSHTUNE_SHUTDOWN_GRACE_S"] = str(grace)
    return env


def _sigterm(proc: subprocess.Popen) -> tuple[float, int]:
    t0 = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    rc = proc.wait(timeout=120)
    return time.monotonic() - t0, rc


def _sigkill_vanish(proc: subprocess.Popen) -> tuple[int, float]:
    """SIGKILL the parent only; (processes of its tree alive after 5 s, seconds until none was)."""
    from services.studies.testing import alive, descendants

    tree = descendants(proc.pid)
    t0 = time.monotonic()
    proc.kill()
    proc.wait(timeout=30)
    while alive(tree) and time.monotonic() - t0 < 5.0:
        time.sleep(0.02)
    left = alive(tree)
    for pid in left:  # clean up after the measurement
        os.kill(pid, signal.SIGKILL)
    return len(left), time.monotonic() - t0


def _wait(predicate: Any, timeout: float, what: str, log: Path) -> None:
    from services.studies.testing import wait_for

    if not wait_for(predicate, timeout, 0.05):
        raise RuntimeError(f"{what} did not happen; log:\n{log.read_text()[-2000:]}")


def _tune(tmp: Path, grace: float | None, kill: bool = False) -> tuple[float, int]:
    from services.studies.testing import HOP, evaluations_done, hushtune

    url = f"sqlite:///{tmp / 'tune.db'}"
    mission = tmp / "hop.json"
    mission.write_text(json.dumps({"waypoints": HOP}))
    log = tmp / "tune.log"
    proc = hushtune("tune", "--algorithm", "gwo", "--settings", '{"population": 6}',
                    "--mission", str(mission), "--max-evals", str(BIG), "--db", url, "--workers", "2",
                    "--no-progress", env=_env(grace), log=log)  # fmt: skip
    try:
        _wait(lambda: evaluations_done(url) >= 12, 180, "12 evaluations", log)
        return _stop(proc, kill)
    finally:
        if proc.poll() is None:
            proc.kill()


def _stop(proc: subprocess.Popen, kill: bool) -> tuple[float, int]:
    """SIGKILL (seconds until its tree is gone, processes left) or SIGTERM (seconds, exit code)."""
    if kill:
        n, took = _sigkill_vanish(proc)
        return took, n
    return _sigterm(proc)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _serve(tmp: Path, grace: float | None, kill: bool = False) -> tuple[float, int]:
    from services.store.testing import migrated_store
    from services.studies.service import create_study
    from services.studies.testing import HOP, evaluations_done, hushtune, short_spec

    url = f"sqlite:///{tmp / 'serve.db'}"
    store = migrated_store(url)
    with store.transaction(write=True) as s:
        sid = create_study(s, short_spec("bench", "gwo", n=BIG, batch=6, mission=HOP)).id
    store.dispose()
    log = tmp / "serve.log"
    port = str(_free_port())
    proc = hushtune("serve", "--db", url, "--port", port, "--workers", "2", env=_env(grace), log=log)
    try:
        _wait(lambda: evaluations_done(url, sid) >= 12, 180, "12 evaluations", log)
        return _stop(proc, kill)
    finally:
        if proc.poll() is None:
            proc.kill()


def _distributed(tmp: Path, grace: float | None, pg_url: str) -> dict[str, tuple[float, int]]:
    """One scheduler and one worker on a running study: SIGTERM the worker, then the scheduler."""
    from services.store import Store
    from services.studies.service import create_study
    from services.studies.testing import evaluations_done, hushtune, short_spec

    broker = f"redis://127.0.0.1:6379/{REDIS_DB}"
    subprocess.run(["redis-cli", "-n", REDIS_DB, "flushdb"], capture_output=True, check=True)
    store = Store(pg_url)
    with store.transaction(write=True) as s:
        sid = create_study(s, short_spec(f"bench-{time.time_ns()}", "random", n=BIG, batch=12,
                                         mission="training_composite")).id  # fmt: skip
    store.dispose()
    wlog, slog = tmp / "worker.log", tmp / "scheduler.log"
    worker = hushtune("worker", "--broker", broker, "--concurrency", "1", env=_env(grace), log=wlog)
    sched = hushtune("scheduler", "--db", pg_url, "--executor", "celery", "--broker", broker,
                     "--chunk-size", "3", "--study", str(sid), env=_env(grace), log=slog)  # fmt: skip
    try:
        _wait(lambda: wlog.exists() and b"ready." in wlog.read_bytes(), 60, "worker ready", wlog)
        start = evaluations_done(pg_url, sid)
        _wait(lambda: evaluations_done(pg_url, sid) >= start + 6, 180, "6 evaluations", slog)
        out = {"worker": _sigterm(worker)}
        out["scheduler"] = _sigterm(sched)
        return out
    finally:
        for proc in (worker, sched):
            if proc.poll() is None:
                proc.kill()


def _servers_up() -> bool:
    from services.store.testing import postgres_available

    redis = subprocess.run(["redis-cli", "-h", "127.0.0.1", "ping"], capture_output=True).returncode == 0
    return redis and postgres_available()


def _summary(samples: list[tuple[float, int]]) -> dict[str, Any]:
    times = [t for t, _ in samples]
    return {
        "median": round(statistics.median(times), 3),
        "max": round(max(times), 3),
        "runs": [round(t, 3) for t in times],
        "exit_codes": [rc for _, rc in samples],
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=3, help="SIGTERM runs per command (default 3)")
    parser.add_argument("--grace", type=float, help="HUSHTUNE_SHUTDOWN_GRACE_S (default: built in)")
    args = parser.parse_args()
    from services.cli._signals import DEFAULT_GRACE_S
    from services.store.testing import fresh_postgres_url

    grace = args.grace if args.grace is not None else DEFAULT_GRACE_S
    samples: dict[str, list[tuple[float, int]]] = {"serve": [], "tune": [], "scheduler": [], "worker": []}
    kills: list[tuple[float, int]] = []
    distributed = _servers_up()
    for rep in range(args.reps):
        for name, run in (("tune", _tune), ("serve", _serve)):
            with tempfile.TemporaryDirectory() as tmp:
                samples[name].append(run(Path(tmp), args.grace))
            print(f"rep {rep}: {name} SIGTERM -> exit {samples[name][-1][0]:.2f} s", flush=True)
        if distributed:
            with fresh_postgres_url() as pg_url, tempfile.TemporaryDirectory() as tmp:
                from services.store.testing import migrated_store

                migrated_store(pg_url).dispose()
                for name, sample in _distributed(Path(tmp), args.grace, pg_url).items():
                    samples[name].append(sample)
                    print(f"rep {rep}: {name} SIGTERM -> exit {sample[0]:.2f} s", flush=True)
    for name, run in (("tune", _tune), ("serve", _serve)):
        with tempfile.TemporaryDirectory() as tmp:
            took, n = run(Path(tmp), args.grace, kill=True)
        kills.append((took, n))
        print(f"{name} SIGKILL: {n} processes left after 5 s; tree gone in {took:.2f} s", flush=True)

    result = {
        "sigterm_to_exit_s": {k: _summary(v) if v else None for k, v in samples.items()},
        "orphans_after_sigkill": sum(n for _, n in kills),
        "children_vanish_after_sigkill_s": round(max(t for t, _ in kills), 3),
        "grace_s": grace,
        "reps": args.reps,
        "distributed": distributed,
    }
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
