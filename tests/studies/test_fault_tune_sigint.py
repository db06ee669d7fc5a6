"""Embedded ``hushtune tune`` interrupted with SIGINT pauses; the same command resumes and finishes."""

from __future__ import annotations

import json
import signal
import subprocess

import pytest
from sqlalchemy import select

from services.store import open_store
from services.store.models import Study, Trial
from services.studies.testing import REPO, evaluations_done, hushtune, python_env, wait_for


@pytest.mark.fault
def test_sigint_pauses_and_rerun_resumes_the_same_study(tmp_path) -> None:  # type: ignore[no-untyped-def]
    url = f"sqlite:///{tmp_path / 'tune.db'}"
    args = [
        "tune",
        "--algorithm",
        "pso",
        "--settings",
        '{"population": 6}',
        "--mission",
        "training_composite",
        "--max-evals",
        "60",
        "--seed",
        "3",
        "--db",
        url,
        "--workers",
        "1",
        "--chunk-size",
        "2",
        "--no-progress",
    ]
    proc = hushtune(*args, env=python_env(), log=tmp_path / "first.log")

    try:
        progressed = wait_for(lambda: evaluations_done(url) >= 8, timeout=90, step=0.05)
        assert progressed, (tmp_path / "first.log").read_text()
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=60) == 130
    finally:
        if proc.poll() is None:
            proc.kill()
    store = open_store(url)
    with store.transaction() as s:
        study = s.scalar(select(Study))
        assert study is not None and study.status == "paused" and study.lease_owner is None
        paused_at, sid = study.n_done, study.id
    assert 8 <= paused_at < 60

    out = subprocess.run(
        [*_python(), *args, "--json"], cwd=REPO, env=python_env(), capture_output=True, text=True, timeout=180
    )
    assert out.returncode == 0, out.stderr[-2000:]
    result = json.loads(out.stdout)
    assert result["study_id"] == sid and result["status"] == "completed" and result["evaluations"] == 60
    with store.transaction() as s:
        assert s.scalar(select(Study.id).where(Study.id != sid)) is None  # no second study was created
        numbers = list(s.scalars(select(Trial.number).where(Trial.study_id == sid).order_by(Trial.number)))
    assert numbers == list(range(60))


def _python() -> list[str]:
    import sys

    return [sys.executable, "-m", "services.cli"]
