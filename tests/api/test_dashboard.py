"""The dashboard script, run in Node against a live API (skipped without `node`).

A minimal DOM and a Plotly stub stand in for the browser; the API, database, scheduler (which flies
the replay's evaluation on a local pool) and simulator are real. Checks that every view fetches
and draws what it should, without a script error.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import httpx
import pytest

from api.app import create_app
from tests.api.conftest import MINIMAL_SPEC, Keys
from tests.api.flow import running_scheduler
from tests.api.helpers import add_trials, live_api, store_baseline

HERE = Path(__file__).resolve().parent
APP_JS = HERE.parents[1] / "api" / "dashboard" / "app.js"


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("node") is None, reason="needs node")
def test_dashboard_views_draw_against_the_live_api(settings, store, keys: Keys) -> None:
    app = create_app(settings, store)
    with live_api(app) as base:
        h = keys.owner
        sid = httpx.post(f"{base}/api/v1/studies", json=MINIMAL_SPEC, headers=h).json()["id"]
        add_trials(store, sid, [300.0, 250.0, 260.0, 200.0], status="completed")
        store_baseline(store, sid)
        cid = httpx.get(f"{base}/api/v1/controllers", headers=h).json()["data"][0]["id"]
        with running_scheduler(store):
            proc = subprocess.run(
                [
                    "node",
                    str(HERE / "dashboard_harness.js"),
                    base,
                    keys.raw["owner"],
                    str(APP_JS),
                    str(sid),
                    str(cid),
                ],
                capture_output=True,
                text=True,
                timeout=240,
            )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["errors"] == [] and out["error"] == ""
    assert out["studyRows"] == 1 and out["bestRows"] > 10 and out["controllers"] >= 1
    drawn = out["drawn"]
    # Best so far: the improvements 300, 250, 200; beside it every finished trial (4).
    assert drawn["plot-convergence"]["points"] == [3, 4]
    assert drawn["plot-decomposition"]["traces"] == 2
    assert drawn["plot-compare"]["traces"] == 1
    assert "completed" in out["live"]
    assert "cost" in out["replay"], out["replay"]
    for plot in ("plot-trajectory", "plot-attitude", "plot-power", "plot-swl", "plot-noisemap"):
        assert plot in drawn, plot
    assert drawn["plot-attitude"]["traces"] == 3
    # plotly.js 3 (the one the plotly package ships) ignores a bare-string title; every chart needs {text}.
    for plot, d in drawn.items():
        assert isinstance(d["title"], dict) and d["title"]["text"], (plot, d["title"])
