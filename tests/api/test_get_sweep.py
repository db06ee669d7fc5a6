"""GET never writes and never simulates: every GET route over a populated database.

The database holds studies (one completed without a stored best controller, the case the old
`GET /controllers` used to "repair" by writing), trials, a stored baseline, controllers, missions,
a campaign and a queued controller evaluation. Every GET operation of the OpenAPI document, plus
the dashboard and docs pages, is requested; afterwards every table is row-identical to before
and the simulator's entry points (made to raise if touched) were never called.
"""

from __future__ import annotations

import re
from typing import Any

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import select

from api.app import create_app
from services.store.db import Store
from services.store.models import Base
from tests.api.conftest import MINIMAL_SPEC, Keys
from tests.api.helpers import GAINS, add_trials, store_baseline

API = "/api/v1"
PAGES = ("/", "/dashboard", "/dashboard/static/main.js", "/dashboard/static/style.css", "/docs", "/health")


def snapshot(store: Store) -> dict[str, list[tuple[Any, ...]]]:
    """Every row of every table, in primary-key order."""
    out = {}
    with store.transaction() as s:
        for table in Base.metadata.sorted_tables:
            stmt = select(table).order_by(*table.primary_key.columns)
            out[table.name] = [tuple(r) for r in s.execute(stmt)]
    return out


def populate(client: TestClient, keys: Keys) -> dict[str, int | str]:
    store = client.app.state.store
    h = keys.owner
    sid = client.post(f"{API}/studies", json=MINIMAL_SPEC, headers=h).json()["id"]
    trial_ids = add_trials(store, sid, [300.0, 250.0, 260.0, 200.0], status="completed")
    store_baseline(store, sid)
    running = client.post(f"{API}/studies", json={**MINIMAL_SPEC, "name": "r"}, headers=h).json()["id"]
    add_trials(store, running, [5.0, None, None], status="running")
    one = {"name": "a", "algorithm": "random", "budget": {"max_evaluations": 2}}
    camp = client.post(f"{API}/campaigns", json={"name": "c", "studies": [one]}, headers=h).json()["id"]
    names = ("kp_pos", "ki_pos", "kd_pos", "kp_alt", "ki_alt", "kd_alt", "kp_att", "ki_att", "kd_att")
    names += ("kp_hsp", "ki_hsp", "kd_hsp", "kp_vsp", "ki_vsp", "kd_vsp")
    ctrl = client.post(
        f"{API}/controllers", json={"name": "mine", "gains": dict(zip(names, GAINS, strict=True))}, headers=h
    ).json()["id"]
    hop = {"name": "hop", "waypoints": [{"x": 0, "y": 0, "z": 5}, {"x": 5, "y": 0, "z": 5}]}
    assert client.post(f"{API}/missions", json=hop, headers=h).status_code == 201
    ev = client.post(f"{API}/controllers/{ctrl}/evaluations", json={"seeds": [0]}, headers=h).json()["id"]
    return {
        "study_id": sid,
        "trial_id": trial_ids[-1],
        "campaign_id": camp,
        "controller_id": ctrl,
        "evaluation_id": ev,
        "mission": "hop",
    }


def get_paths(client: TestClient, ids: dict[str, int | str]) -> list[str]:
    """Every GET path of the OpenAPI document with its parameters filled in, and the pages."""
    paths = []
    for path, item in client.get("/openapi.json").json()["paths"].items():
        if "get" not in item:
            continue
        filled = re.sub(r"{(\w+)}", lambda m: str(ids[m.group(1)]), path)
        if filled.endswith("/events"):
            filled += "?max_seconds=1"
        paths.append(filled)
    return paths + list(PAGES)


@pytest.mark.parametrize("caller", ["anonymous", "reader"])
def test_every_get_leaves_the_database_unchanged_and_never_simulates(
    settings, store: Store, keys: Keys, monkeypatch: pytest.MonkeyPatch, caller: str
) -> None:
    app = create_app(settings.model_copy(update={"api_public_read": True}), store)
    with TestClient(app) as client:
        ids = populate(client, keys)
        headers = {} if caller == "anonymous" else keys.reader
        # NOTE: authenticating stamps api_keys.last_used_at, at most once a minute per key (the one
        # write a read can cause, services.keys.touch); this first request takes it before the
        # snapshot, so the sweep below must change nothing at all.
        assert client.get(f"{API}/studies", headers=headers).status_code == 200
        before = snapshot(store)
        calls = refuse_simulation(monkeypatch)
        paths = get_paths(client, ids)
        assert len(paths) > 20
        for path in paths:
            r = client.get(path, headers=headers)
            assert r.status_code < 500, (path, r.status_code, r.text[:200])
        best = client.get(f"{API}/studies/{ids['study_id']}/best", headers=headers).json()
        assert best["baseline_status"] == "evaluated"  # the stored baseline, read not flown
        after = snapshot(store)
    assert calls == []
    assert after == before


def refuse_simulation(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """Replace the simulator's entry points by sentinels that record the call and raise."""
    import sim.acoustics.noise_map
    import sim.engine

    calls: list[str] = []

    def sentinel(name: str) -> Any:
        def refuse(*args: Any, **kwargs: Any) -> Any:
            calls.append(name)
            raise AssertionError(f"{name} called by a GET request")

        return refuse

    monkeypatch.setattr(sim.engine, "evaluate", sentinel("sim.engine.evaluate"))
    monkeypatch.setattr(sim.engine, "simulate_trace", sentinel("sim.engine.simulate_trace"))
    monkeypatch.setattr(sim.acoustics.noise_map, "ground_noise_map", sentinel("ground_noise_map"))
    return calls


def test_building_the_app_imports_no_simulator() -> None:
    """In a fresh interpreter: the app, its routes and schemas load without `sim` (the API translates)."""
    import subprocess
    import sys
    from pathlib import Path

    code = (
        "import sys\n"
        "from api.app import create_app\n"
        "from api.settings import ApiSettings\n"
        "app = create_app(ApiSettings(database_url='sqlite://'), store=object())\n"
        "app.openapi()\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('sim', 'numba', 'torch', 'worker')))\n"
    )
    root = Path(__file__).resolve().parents[2]
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=root, capture_output=True, text=True, check=True, timeout=120
    )
    assert out.stdout.strip() == "[]", out.stdout
