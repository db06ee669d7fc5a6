"""Helpers for tests and benchmarks that run real studies: short missions, real processes.

Nothing here replaces the simulator, the queue or the database: a *short
mission* is a real scenario (one hover waypoint) that the real simulator flies
in milliseconds, and the worker/scheduler helpers start real processes.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[2]
HOVER = [{"x": 0.0, "y": 0.0, "z": 5.0}]
"""A one-waypoint mission: climb to 5 m and hold (about 2 s of flight)."""
HOP = [{"x": 0.0, "y": 0.0, "z": 5.0}, {"x": 5.0, "y": 0.0, "z": 5.0}]
"""Two waypoints: climb, then a 5 m hop."""

#: Small populations/trainings so a few generations fit in a test.
SMALL_SETTINGS: dict[str, dict[str, Any]] = {
    "random": {},
    "ga": {"population": 6},
    "pso": {"population": 6},
    "gwo": {"population": 6},
    "cmaes": {"population": 6},
    "bo": {"n_initial": 6, "n_candidates": 200, "fit_iterations": 5},
    "sac": {},
    "td3": {},
    "nsga2": {"population": 6},
    "smsemoa": {"population": 6},
    "parego": {"n_initial": 6, "n_candidates": 200, "fit_iterations": 5},
}


def short_spec(
    name: str, algorithm: str = "random", n: int = 12, *, batch: int = 6, **extra: Any
) -> dict[str, Any]:
    """A StudySpec dict on the hover mission with ``n`` evaluations in batches of ``batch``."""
    spec: dict[str, Any] = {
        "name": name,
        "algorithm": algorithm,
        "settings": dict(SMALL_SETTINGS.get(algorithm, {})),
        "mission": HOVER,
        "warm_start": "manual",
        "budget": {"max_evaluations": n},
        "batch_size": batch,
        "seed": 7,
    }
    spec.update(extra)
    return spec


def python_env(**overrides: str) -> dict[str, str]:
    """The environment for a child hushtune process (threads pinned, overrides applied)."""
    env = dict(os.environ)
    env.update({"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "PYTHONUNBUFFERED": "1"})
    env.update(overrides)
    return env


def hushtune(*args: str, env: dict[str, str] | None = None, log: Path | None = None) -> subprocess.Popen:
    """Start ``python -m services.cli ARGS`` in its own process group."""
    out = open(log, "ab") if log is not None else subprocess.DEVNULL  # noqa: SIM115 - closed by the child
    return subprocess.Popen(
        [sys.executable, "-m", "services.cli", *args],
        cwd=REPO,
        env=env or python_env(),
        stdout=out,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )


def kill9(proc: subprocess.Popen) -> None:
    """SIGKILL a child and its whole process group (e.g. a Celery worker and its pool)."""
    with suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)


def stop(proc: subprocess.Popen, timeout: float = 20.0) -> None:
    """SIGTERM a child's process group, then SIGKILL it if it does not exit in time."""
    if proc.poll() is not None:
        return
    try:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=timeout)
    except (ProcessLookupError, subprocess.TimeoutExpired):
        kill9(proc)


@contextmanager
def celery_workers(
    broker: str, n: int = 1, *, log_dir: Path, env: dict[str, str] | None = None, ready_timeout: float = 60.0
) -> Iterator[list[subprocess.Popen]]:
    """Start ``n`` real ``hushtune worker --concurrency 1`` processes; stop them afterwards."""
    procs: list[subprocess.Popen] = []
    logs = []
    try:
        for i in range(n):
            log = log_dir / f"worker{i}.log"
            logs.append(log)
            procs.append(
                hushtune(
                    "worker",
                    "--broker",
                    broker,
                    "--concurrency",
                    "1",
                    "--hostname",
                    f"w{i}@%h",
                    "--log-level",
                    "INFO",
                    env=env,
                    log=log,
                )
            )
        end = time.monotonic() + ready_timeout
        while time.monotonic() < end:
            if all(lg.exists() and b"ready." in lg.read_bytes() for lg in logs):
                break
            if any(p.poll() is not None for p in procs):
                raise RuntimeError(
                    "a worker exited early: " + " | ".join(lg.read_text()[-500:] for lg in logs)
                )
            time.sleep(0.2)
        else:
            raise RuntimeError("workers did not become ready")
        yield procs
    finally:
        for p in procs:
            stop(p)



def evaluations_done(url: str, study_id: int | None = None) -> int:
    """Finished trials of a study (the first one if ``study_id`` is None) as another process wrote
    them; 0 while the database is not there yet or is being migrated."""
    from sqlalchemy import select

    from services.store import open_store
    from services.store.models import Study

    try:
        store = open_store(url)
    except Exception:
        return 0
    try:
        with store.transaction() as s:
            stmt = select(Study.n_complete + Study.n_failed)
            if study_id is not None:
                stmt = stmt.where(Study.id == study_id)
            return int(s.scalar(stmt.order_by(Study.id).limit(1)) or 0)
    except Exception:
        return 0
    finally:
        store.dispose()

def wait_for(predicate: Any, timeout: float, step: float = 0.1) -> bool:
    """Poll ``predicate()`` until it is true or ``timeout`` seconds pass; return its last value."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(step)
    return bool(predicate())


# ---------------------------------------------------------------------- process trees (Linux /proc)
def _ppid_and_state(pid: int) -> tuple[int, str] | None:
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            fields = fh.read().rsplit(b")", 1)[1].split()
    except (OSError, IndexError):
        return None
    return int(fields[1]), fields[0].decode()


def descendants(root: int) -> set[int]:
    """Every live process below ``root`` (children, their children...), from /proc."""
    parents: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            info = _ppid_and_state(int(entry))
            if info is not None and info[1] not in ("Z", "X"):
                parents.setdefault(info[0], []).append(int(entry))
    out: set[int] = set()
    todo = [root]
    while todo:
        for child in parents.get(todo.pop(), []):
            if child not in out:
                out.add(child)
                todo.append(child)
    return out


def alive(pids: set[int]) -> set[int]:
    """The pids of ``pids`` that still run (a zombie waiting for its reaper does not)."""
    out = set()
    for pid in pids:
        info = _ppid_and_state(pid)
        if info is not None and info[1] not in ("Z", "X"):
            out.add(pid)
    return out
