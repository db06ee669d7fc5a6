"""Distributed mode: a controller evaluation over HTTP, flown by a `hushtune scheduler` on Celery workers.

PostgreSQL, Redis (its own database, ``HUSHTUNE_TEST_REDIS_DB``), a real `hushtune worker` and a
real `hushtune scheduler` process; the API in this process is the API only (as
`hushtune serve --mode distributed`). See `tests.api.evaluation_checks` for what is checked.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Iterator

import pytest
from fastapi.testclient import TestClient

from api.app import create_app
from api.settings import ApiSettings
from services.keys import create_key
from services.store.db import Store
from services.studies.testing import REPO
from tests.api.evaluation_checks import fly_and_check, reads_import_no_simulator

pytestmark = [pytest.mark.integration, pytest.mark.slow]


def _start(args: list[str], env: dict[str, str]) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "services.cli", *args, "--log-level", "warning"],
        env={**os.environ, **env}, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip


def _stop(proc: subprocess.Popen) -> str:
    proc.send_signal(signal.SIGTERM)
    try:
        out, _ = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return out or ""


@pytest.fixture
def fleet(pg_url: str, redis_url: str) -> Iterator[None]:
    """A Celery worker and a scheduler on ``pg_url``/``redis_url``, stopped afterwards."""
    env = {"HUSHTUNE_BROKER_URL": redis_url, "HUSHTUNE_DATABASE_URL": pg_url, "HUSHTUNE_EXECUTOR": "celery"}
    worker = _start(["worker", "--broker", redis_url, "--concurrency", "1", "--max-runtime", "600"], env)
    scheduler = _start(["scheduler", "--db", pg_url, "--executor", "celery", "--broker", redis_url], env)
    try:
        yield
    finally:
        logs = _stop(scheduler) + _stop(worker)
        assert "Traceback" not in logs, logs


def test_evaluation_is_flown_once_on_celery(pg_url: str, redis_url: str, fleet: None) -> None:
    store = Store(pg_url)
    try:
        owner, _ = create_key(store, "celery-owner", "read,write")
        reader, _ = create_key(store, "celery-reader", "read")
        app = create_app(ApiSettings(database_url=pg_url, executor="celery", broker_url=redis_url), store)
        with TestClient(app) as client:
            assert client.get("/health").json()["broker"] == "ok"
            eid = fly_and_check(
                client, store, {"Authorization": f"Bearer {owner}"}, {"Authorization": f"Bearer {reader}"}
            )
        reads_import_no_simulator(pg_url, reader, eid)
    finally:
        store.dispose()
