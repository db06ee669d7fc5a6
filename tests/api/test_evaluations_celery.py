"""A controller evaluation through the Celery executor: real Redis broker, a real worker process.

Uses its own Redis database number, so it never shares a queue with other tests' workers.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from fastapi.testclient import TestClient

from api.app import create_app
from tests.api.conftest import Keys

pytestmark = pytest.mark.integration
BROKER = "redis://127.0.0.1:6379/7"


@pytest.mark.slow
def test_evaluation_runs_on_celery_worker(settings, store, keys: Keys) -> None:
    redis = pytest.importorskip("redis")
    try:
        redis.Redis.from_url(BROKER, socket_connect_timeout=1).ping()
    except redis.RedisError as exc:
        pytest.skip(f"Redis not reachable: {exc}")
    from sim.engine import evaluate
    from sim.gains import named_gains
    from sim.params import Scenario

    worker = subprocess.Popen(
        [sys.executable, "-m", "services.cli", "worker", "--broker", BROKER, "--concurrency", "1",
         "--max-runtime", "300", "--log-level", "warning"],
        env={**os.environ, "HUSHTUNE_BROKER_URL": BROKER},
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    try:
        cfg = settings.model_copy(
            update={"executor": "celery", "broker_url": BROKER, "api_evaluation_workers": 1}
        )
        app = create_app(cfg, store, run_evaluations=True)
        with TestClient(app) as client:
            assert client.get("/health").json()["broker"] == "ok"
            cid = client.get("/api/v1/controllers?source=manual", headers=keys.reader).json()["data"][0]["id"]
            r = client.post(
                f"/api/v1/controllers/{cid}/evaluations",
                json={"mission": "unseen_test", "seeds": [0, 5], "turbulence": {"enabled": True}},
                headers=keys.owner,
            )
            assert r.status_code == 202
            url = r.json()["links"]["self"]
            deadline = time.time() + 180
            ev = r.json()
            while ev["status"] in ("queued", "running") and time.time() < deadline:
                time.sleep(0.5)
                ev = client.get(url, headers=keys.reader).json()
        assert ev["status"] == "complete", ev["error"]
        scenario = Scenario.from_dict(store_scenario(store, ev["id"]))
        direct = evaluate(np.asarray([named_gains("manual")] * 2), scenario, np.asarray([0, 5]))
        assert [p["cost"] for p in ev["per_seed"]] == pytest.approx([d.cost for d in direct], rel=1e-12)
        assert math.isclose(ev["cost"], (direct[0].cost + direct[1].cost) / 2, rel_tol=1e-12)
        assert direct[0].cost != direct[1].cost  # turbulence seeds matter
    finally:
        worker.send_signal(signal.SIGTERM)
        try:
            worker.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            worker.kill()
            worker.communicate()


def store_scenario(store, evaluation_id: int) -> dict:
    from services.store.models import ControllerEvaluation

    with store.transaction() as s:
        return s.get(ControllerEvaluation, evaluation_id).scenario
