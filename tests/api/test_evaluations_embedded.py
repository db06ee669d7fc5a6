"""Embedded mode: a controller evaluation, its traces and noise maps over HTTP, flown by the scheduler.

SQLite, the API in this process, and the scheduler in this process too (as `hushtune serve` runs it)
driving a real local process pool; the workers are the pool's processes. See
`tests.api.evaluation_checks` for what is checked.
"""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from api.app import create_app
from tests.api.conftest import Keys
from tests.api.evaluation_checks import fly_and_check, reads_import_no_simulator
from tests.api.flow import running_scheduler


@pytest.mark.slow
def test_evaluation_is_flown_once_by_the_in_process_scheduler(
    settings, store, keys: Keys, db_url: str
) -> None:
    app = create_app(settings, store)
    with TestClient(app) as client, running_scheduler(store) as (_, flights):
        eid = fly_and_check(client, store, keys.owner, keys.reader, dispatched=lambda: flights.dispatched)
    reads_import_no_simulator(db_url, keys.raw["reader"], eid)
