"""The full flow over HTTP on SQLite, with a real scheduler, local process pool and simulator.

The study and the controller evaluation both run on the scheduler (as under `hushtune serve`).
"""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from api.app import create_app
from tests.api.conftest import Keys
from tests.api.flow import run_flow


@pytest.mark.slow
def test_full_flow_sqlite(settings, store, keys: Keys) -> None:
    app = create_app(settings, store)
    with TestClient(app) as client:
        run_flow(client, store, keys.owner, keys.reader)
