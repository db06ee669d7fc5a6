"""Crash and shutdown rules of the scheduler: gone holders, studies whose every trial fails.

- A lease held by a process of this host that no longer runs is free at once (a restart after
  SIGKILL does not wait out the TTL); a live holder's is not, even in this very process.
- A study whose budget runs out with no completed trial ends ``failed`` with the reason.
"""

from __future__ import annotations

import os
import socket
import subprocess

import pytest
from sqlalchemy import select

from services.executors.local import LocalExecutor
from services.liveness import is_gone, process_name
from services.store import Store
from services.store.models import Study, Trial
from services.studies import lease
from services.studies.scheduler import Scheduler
from services.studies.service import create_study
from services.studies.testing import short_spec
from tests.studies.test_studies_lease import any_store  # noqa: F401 - the fixture
from worker.evaluate import FAULT_ENV

HOST = socket.gethostname()


def _dead_pid() -> int:
    proc = subprocess.Popen(["true"])
    proc.wait()  # reaped: the pid runs no more
    return proc.pid


def test_is_gone_judges_only_names_of_this_host_by_their_process() -> None:
    mine = process_name()
    assert not is_gone(mine)  # made in this process
    assert is_gone(f"{HOST}:{os.getpid()}:0123abcd")  # this pid, not made here: an earlier process
    assert is_gone(f"{HOST}:{_dead_pid()}:0123abcd")
    assert not is_gone(f"{HOST}:{os.getppid()}:0123abcd")  # runs
    assert not is_gone(f"elsewhere:{_dead_pid()}:0123abcd")  # another host: the TTL decides
    assert not any(is_gone(n) for n in (None, "", "sched-0", f"{HOST}:x:1", "a:b"))


def test_a_gone_holders_lease_is_taken_at_once(any_store: Store) -> None:  # noqa: F811
    with any_store.transaction(write=True) as s:
        gone_id = create_study(s, short_spec("gone", "random", n=4)).id
        live_id = create_study(s, short_spec("live", "random", n=4)).id
    dead, live = f"{HOST}:{_dead_pid()}:0123abcd", process_name()
    with any_store.transaction(write=True) as s:
        assert lease.acquire(s, gone_id, dead, ttl_s=600)
        assert lease.acquire(s, live_id, live, ttl_s=600)
    with any_store.transaction(write=True) as s:
        assert lease.runnable_study_ids(s) == [gone_id]
        assert not lease.acquire(s, live_id, "B", ttl_s=60)
        assert lease.acquire(s, gone_id, "B", ttl_s=60)
    with any_store.transaction() as s:
        assert s.get(Study, gone_id).lease_owner == "B"  # type: ignore[union-attr]
        assert s.get(Study, live_id).lease_owner == live  # type: ignore[union-attr]


@pytest.mark.fault
def test_a_study_whose_every_trial_fails_ends_failed_with_the_reason(
    sqlite_store: Store, monkeypatch: pytest.MonkeyPatch
) -> None:
    # Common seeding: every trial (and the baseline) flies the study seed, which the fault
    # injection makes raise inside the real worker payload.
    spec = short_spec("doomed", "random", n=6, batch=3)
    monkeypatch.setenv(FAULT_ENV, str(spec["seed"]))
    with sqlite_store.transaction(write=True) as s:
        sid = create_study(s, spec).id
    with LocalExecutor(workers=1, chunk_size=3) as ex:  # spawned after setenv
        assert Scheduler(sqlite_store, ex, max_attempts=1).drive(sid) == "failed"
    with sqlite_store.transaction() as s:
        study = s.get(Study, sid)
        assert study is not None
        statuses = list(s.scalars(select(Trial.status).where(Trial.study_id == sid)))
        assert statuses == ["failed"] * 6
        assert (study.status, study.n_complete, study.n_failed) == ("failed", 0, 6)
        assert study.error is not None and "every trial failed (6 of 6)" in study.error
        assert "InjectedFault" in study.error and study.finished_at is not None
        assert study.lease_owner is None and study.best_cost is None


def test_the_grace_period_is_a_positive_number_or_a_one_line_error(
    tmp_path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:  # type: ignore[no-untyped-def]
    from services.cli import main

    db = f"sqlite:///{tmp_path / 'x.db'}"
    assert main(["scheduler", "--db", db, "--grace", "0"]) == 2
    assert "--grace: must be a positive number of seconds" in capsys.readouterr().err
    monkeypatch.setenv("HUSHTUNE_SHUTDOWN_GRACE_S", "soon")
    assert main(["scheduler", "--db", db]) == 2
    err = capsys.readouterr().err
    assert "HUSHTUNE_SHUTDOWN_GRACE_S: not a number" in err and "Traceback" not in err
