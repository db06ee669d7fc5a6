"""SIGTERM stops every long-running command gracefully; SIGKILL of a parent leaves no orphan.

Real processes on real work: ``tune`` and ``serve`` on SQLite with a local pool, ``scheduler``
and ``worker`` on PostgreSQL + Redis with real Celery workers. Each command gets SIGTERM in
the middle of a study and must exit 0 within the grace period, with the study's lease
released (a successor resumes at once), no process of its tree left, and the resumed study
equal, trial for trial, to an uninterrupted run of the same spec. A SIGKILLed ``tune`` must
leave no pool process behind either (each watches its parent), and its successor must not
wait for the dead run's lease.
"""

from __future__ import annotations

import contextlib
import json
import re
import signal
import socket
import subprocess
import threading
import time
from pathlib import Path
from typing import Any

import pytest
from sqlalchemy import select

from services.executors.celery_executor import CeleryExecutor
from services.executors.local import LocalExecutor
from services.jobs import queries as job_queries
from services.store import Store, open_store
from services.store.models import ControllerEvaluation, Flight, Study, Trial
from services.store.testing import migrated_store
from services.studies.scheduler import Scheduler
from services.studies.service import create_study
from services.studies.spec import WaypointSpec
from services.studies.testing import (
    HOP,
    alive,
    celery_workers,
    descendants,
    evaluations_done,
    hushtune,
    python_env,
    short_spec,
    stop,
    wait_for,
)
from tests.jobs.conftest import add_controller
from tests.studies.test_fault_scheduler_kill import _sequence

pytestmark = [pytest.mark.fault, pytest.mark.slow]

DEFAULT_BOUND_S = 10.0
"""The issue's target from SIGTERM to exit for serve and tune with the default grace."""


# ---------------------------------------------------------------------- process trees
def vanish(pids: set[int], timeout: float) -> bool:
    """Whether every process of ``pids`` is gone within ``timeout`` seconds (the multiprocessing
    resource tracker, for one, exits on its own a moment after the last process holding it)."""
    return wait_for(lambda: not alive(pids), timeout=timeout, step=0.05)


def _cmdlines(pids: set[int]) -> list[str]:
    out = []
    for pid in sorted(pids):
        with contextlib.suppress(OSError):
            out.append(Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()[:200])
    return out


def sigterm_and_time(proc: subprocess.Popen, timeout: float = 60.0) -> tuple[int, float]:
    """SIGTERM the process (not its group: only what a service manager sends); (exit code, seconds)."""
    t0 = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    try:
        rc = proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGABRT)  # PYTHONFAULTHANDLER (`_env`): every thread's stack to the log
        proc.wait(timeout=10)
        raise
    return rc, time.monotonic() - t0


def _env(**overrides: str) -> dict[str, str]:
    return python_env(PYTHONFAULTHANDLER="1", **overrides)


def _study(store: Store, sid: int) -> Study:
    with store.transaction() as s:
        study = s.get(Study, sid)
        assert study is not None
        s.expunge(study)
        return study


# ---------------------------------------------------------------------- tune
TUNE_N = 96
TUNE_SPEC: dict[str, Any] = {
    "algorithm": "pso",
    "settings": {"population": 6},
    "search_box": "bounded",
    "warm_start": "manual",
    "mission": HOP,
    "turbulence": {"enabled": False, "seeding": "common"},
    "budget": {"max_evaluations": TUNE_N},
    "seed": 3,
}
"""What the ``tune`` arguments below describe (the reference study is created from it)."""


def test_tune_sigterm_then_sigkill_resume_identically_without_orphans(
    tmp_path: Path, local_pool: LocalExecutor
) -> None:
    url = f"sqlite:///{tmp_path / 'tune.db'}"
    mission = tmp_path / "hop.json"
    mission.write_text(json.dumps({"waypoints": HOP}))
    args = ["tune", "--algorithm", "pso", "--settings", '{"population": 6}', "--mission", str(mission),
            "--max-evals", str(TUNE_N), "--seed", "3", "--db", url, "--workers", "2", "--chunk-size", "2",
            "--no-progress"]  # fmt: skip
    log = tmp_path / "tune.log"

    # 1. SIGTERM mid-study: paused, lease released, exit 0 within the bound, nothing left running.
    first = hushtune(*args, env=_env(), log=log)
    try:
        done = wait_for(lambda: evaluations_done(url, 1) >= 12, timeout=120, step=0.05)
        assert done, log.read_text()[-2000:]
        tree = descendants(first.pid)
        assert tree, "the local pool should be running"
        rc, took = sigterm_and_time(first)
    finally:
        stop(first)
    assert rc == 0 and took <= DEFAULT_BOUND_S, (rc, took, log.read_text()[-2000:])
    assert vanish(tree, 2.0), f"processes outlived a graceful stop: {_cmdlines(alive(tree))}"
    store = open_store(url)
    study = _study(store, 1)
    assert study.status == "paused" and study.lease_owner is None and study.n_done < TUNE_N

    # 2. Resumed, then SIGKILLed (the parent only, as the OOM killer would): the pool follows it.
    second = hushtune(*args, env=_env(), log=log)
    try:
        paused = study.n_done
        progressed = wait_for(lambda: paused + 12 <= evaluations_done(url, 1), timeout=120, step=0.05)
        assert progressed, log.read_text()[-2000:]
        tree = descendants(second.pid)
        second.kill()
        second.wait(timeout=10)
        assert vanish(tree, 5.0), f"orphans: {_cmdlines(alive(tree))}"
    finally:
        stop(second)
    assert _study(store, 1).n_done < TUNE_N, "the kill came too late"

    # 3. The next driver takes the dead run's lease at once (the default lease lasts 10 s).
    assert _study(store, 1).lease_owner is not None
    assert Scheduler(store, local_pool, pause_on_stop=True).drive(1) == "completed"
    with store.transaction(write=True) as s:
        ref = create_study(s, {**TUNE_SPEC, "name": "reference"}).id
    assert Scheduler(store, local_pool).drive(ref) == "completed"
    got, want = _sequence(store, 1), _sequence(store, ref)
    assert len(got) == TUNE_N and got == want, "the interrupted study differs from an uninterrupted run"
    store.dispose()


# ---------------------------------------------------------------------- serve
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


SERVE_N = 96


def _serve_spec(name: str) -> dict[str, Any]:
    return short_spec(name, "gwo", n=SERVE_N, batch=6, mission=HOP)


def test_serve_sigterm_releases_the_lease_and_hands_flights_back(
    tmp_path: Path, local_pool: LocalExecutor
) -> None:
    url = f"sqlite:///{tmp_path / 'serve.db'}"
    store = migrated_store(url)
    with store.transaction(write=True) as s:
        sid = create_study(s, _serve_spec("served")).id
    cid = add_controller(store)
    with store.transaction(write=True) as s:
        # Enough flying (16 seeds, the most an evaluation takes) that some flights are still in
        # the air when the scheduler takes the study's lease, on a fast machine too.
        mission = [WaypointSpec(**w) for w in (HOP[0], {"x": 60.0, "y": 0.0, "z": 5.0})]
        eid = job_queries.create_evaluation(s, cid, mission=mission, seeds=list(range(1, 17))).id
    log = tmp_path / "serve.log"
    proc = hushtune("serve", "--db", url, "--port", str(_free_port()), "--workers", "2", env=_env(), log=log)

    def flights_running() -> int:
        with store.transaction() as s:
            return len(list(s.scalars(select(Flight.id).where(Flight.status == "running"))))

    try:
        # The scheduler flies queued flights while its pool warms up, then leases the study: stop
        # it while both are in hand (the study leased, flights still running).
        def in_hand() -> bool:
            return flights_running() > 0 and _study(store, sid).lease_owner is not None

        assert wait_for(in_hand, 120, 0.05), log.read_text()[-2000:]
        tree = descendants(proc.pid)
        rc, took = sigterm_and_time(proc)
    finally:
        stop(proc)
    assert rc == 0 and took <= DEFAULT_BOUND_S, (rc, took, log.read_text()[-3000:])
    assert vanish(tree, 2.0), f"processes outlived a graceful stop: {_cmdlines(alive(tree))}"
    study = _study(store, sid)
    assert study.status == "running" and study.lease_owner is None and study.n_done < SERVE_N
    with store.transaction() as s:
        rows = s.scalars(select(Flight).where(Flight.evaluation_id == eid))
        flights = [(f.status, f.attempts) for f in rows]
    # Handed back, not abandoned: queued again with the interrupted dispatch uncounted.
    assert all(st != "running" for st, _ in flights), flights
    assert all(n == 0 for st, n in flights if st == "queued") and any(st == "queued" for st, _ in flights)

    # A successor resumes both at once: the study equals an uninterrupted run, the flights finish.
    from services.jobs import FlightDispatcher

    sched = Scheduler(store, local_pool, sources=[FlightDispatcher(store)])
    assert sched.drive(sid) == "completed"
    assert wait_for(lambda: sched.shared.idle(0.25) or _evaluation_done(store, eid), 120, 0.0)
    with store.transaction(write=True) as s:
        ref = create_study(s, _serve_spec("reference")).id
    assert Scheduler(store, local_pool).drive(ref) == "completed"
    assert _sequence(store, sid) == _sequence(store, ref)
    store.dispose()


def _evaluation_done(store: Store, eid: int) -> bool:
    with store.transaction() as s:
        status = s.scalar(select(ControllerEvaluation.status).where(ControllerEvaluation.id == eid))
    return status == "complete"


# ---------------------------------------------------------------------- scheduler and worker
def _dist_spec(name: str, n: int, batch: int) -> dict[str, Any]:
    spec = short_spec(name, "random", n=n, batch=batch)
    spec["mission"] = "training_composite"
    return spec


@pytest.mark.integration
def test_scheduler_sigterm_releases_the_lease_and_a_successor_adopts_at_once(
    pg_url: str, redis_url: str, tmp_path: Path, local_pool: LocalExecutor
) -> None:
    n, batch = 24, 12
    store = Store(pg_url)
    with store.transaction(write=True) as s:
        sid = create_study(s, _dist_spec("sigterm", n, batch)).id
        ref = create_study(s, _dist_spec("sigterm-reference", n, batch)).id
    assert Scheduler(store, local_pool).drive(ref) == "completed"
    args = ("scheduler", "--db", pg_url, "--executor", "celery", "--broker", redis_url,
            "--chunk-size", "3", "--study", str(sid), "--until-idle")  # fmt: skip
    env = _env(HUSHTUNE_POLL_INTERVAL_S="0.2")  # the default 30 s lease: a wait would show
    with celery_workers(redis_url, 1, log_dir=tmp_path):
        first = hushtune(*args, env=env, log=tmp_path / "first.log")
        try:
            assert wait_for(lambda: _study(store, sid).n_done >= 3, timeout=90, step=0.01)
            rc, took = sigterm_and_time(first)
        finally:
            stop(first)
        assert rc == 0 and took <= DEFAULT_BOUND_S, (rc, took, (tmp_path / "first.log").read_text()[-3000:])
        study = _study(store, sid)
        assert study.lease_owner is None and study.status == "running" and study.n_done < n
        t0 = time.monotonic()
        second = hushtune(*args, env=env, log=tmp_path / "second.log")
        try:
            assert second.wait(timeout=120) == 0, (tmp_path / "second.log").read_text()[-3000:]
        finally:
            stop(second)
        assert time.monotonic() - t0 < 60
    with store.transaction() as s:
        assert s.get(Study, sid).status == "completed"  # type: ignore[union-attr]
    assert _sequence(store, sid) == _sequence(store, ref)
    store.dispose()


@pytest.mark.integration
def test_worker_sigterm_hands_its_batch_back_to_another_worker(
    pg_url: str, redis_url: str, tmp_path: Path, local_pool: LocalExecutor
) -> None:
    # One chunk of the whole generation (several seconds of work on one worker process), so the
    # batch is surely unfinished when the grace's drain time (3 s of 6) is over and it is handed
    # back; the other 3 s leave Celery's own stop (1-3 s) room on a busy machine.
    n = 128
    store = Store(pg_url)
    with store.transaction(write=True) as s:
        sid = create_study(s, _dist_spec("worker-sigterm", n, n)).id
        ref = create_study(s, _dist_spec("worker-sigterm-reference", n, n)).id
    assert Scheduler(store, local_pool).drive(ref) == "completed"
    grace = 6.0
    log0 = tmp_path / "w0.log"
    w0 = hushtune("worker", "--broker", redis_url, "--concurrency", "1", "--hostname", "w0@%h",
                  "--grace", str(grace), env=_env(), log=log0)  # fmt: skip
    try:
        assert wait_for(lambda: log0.exists() and b"ready." in log0.read_bytes(), 60, 0.1)
        executor = CeleryExecutor(redis_url, chunk_size=n, taper=False)
        sched = Scheduler(store, executor, batch_deadline_s=300, max_attempts=2)
        outcome: list[str] = []
        driver = threading.Thread(target=lambda: outcome.append(sched.drive(sid)), daemon=True)
        driver.start()
        assert wait_for(lambda: "received" in log0.read_text(), 60, 0.01)  # the big chunk
        tree = descendants(w0.pid)
        rc, took = sigterm_and_time(w0)
        # Status 0 also says the grace's watchdog did not fire (it exits 1); the margin is the reaping.
        assert rc == 0 and took <= grace + 0.5, (rc, took, log0.read_text()[-3000:])
        assert vanish(tree, 2.0), _cmdlines(alive(tree))
        # The batch it held was not finished: it went back to the queue (handed back by the
        # drain, or returned by Celery if the pool had not started it yet)...
        held = re.findall(r"evaluate_batch\[(\w+)\] received", log0.read_text())
        assert held and f"{held[0]}] succeeded" not in log0.read_text(), log0.read_text()[-3000:]
        with celery_workers(redis_url, 1, log_dir=tmp_path):  # ...and another worker takes it up
            driver.join(timeout=120)
        executor.close()
        assert f"evaluate_batch[{held[0]}] succeeded" in (tmp_path / "worker0.log").read_text()
    finally:
        stop(w0)
    assert outcome == ["completed"]
    assert _sequence(store, sid) == _sequence(store, ref)
    with store.transaction() as s:
        study = s.get(Study, sid)
        assert study is not None and study.n_failed == 0
        # Redelivered by the broker under the same task, not re-dispatched by the scheduler.
        assert set(s.scalars(select(Trial.attempts).where(Trial.study_id == sid))) == {1}
    store.dispose()
