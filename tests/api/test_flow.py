"""The full flow over HTTP on SQLite, with a real scheduler, local process pool and simulator.

The controller evaluation runs on the app's own runner (as under `hushtune serve`), which makes
its executor from the settings (`local`, one process).
"""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from api.app import create_app
from tests.api.conftest import Keys
from tests.api.flow import run_flow


@pytest.mark.slow
def test_full_flow_sqlite(settings, store, keys: Keys) -> None:
    app = create_app(settings.model_copy(update={"api_evaluation_workers": 1}), store, run_evaluations=True)
    with TestClient(app) as client:
        run_flow(client, store, keys.owner, keys.reader)
