"""The dashboard's Pareto view in a real browser (Debian's Chromium via Playwright).

A real multi-objective study (NSGA-II, the real simulator on the local pool) is driven by the
scheduler; the scatter must show exactly the front `GET /studies/{id}/pareto` serves, the knee
as its own marker, and the Save button must store the knee's gains as a controller.
"""

from __future__ import annotations

import httpx
import pytest

from api.app import create_app
from api.settings import ApiSettings
from services.executors.local import LocalExecutor
from services.studies.scheduler import Scheduler
from services.studies.testing import HOP, short_spec
from tests.api.conftest import Keys
from tests.api.helpers import live_api, post_study
from tests.api.test_dashboard_browser import _data, _wait_drawn
from tests.api.test_dashboard_views_browser import _paste_key
from tests.browser import BrowserPage

API = "/api/v1"
OBJS = ["mission_time_s", "energy_j", "mean_swl_db"]


@pytest.mark.slow
def test_pareto_view_draws_the_front_and_saves_the_knee(  # type: ignore[no-untyped-def]
    db_url, store, keys: Keys, page: BrowserPage, local_pool: LocalExecutor
) -> None:
    app = create_app(ApiSettings(database_url=db_url, api_public_read=True), store)
    with live_api(app) as base:
        spec = short_spec("front", "nsga2", n=18, batch=6, mission=HOP, objectives=OBJS)
        sid = post_study(base, spec, keys.owner)
        assert Scheduler(store, local_pool).drive(sid) == "completed"
        served = httpx.get(f"{base}{API}/studies/{sid}/pareto?limit=5000", headers=keys.reader).json()
        page.goto(f"{base}/dashboard#/pareto/{sid}")
        _wait_drawn(page, "plot-pareto", 2)
        front, knee = _data(page, "plot-pareto")
        assert front["x"] == [p["objectives"]["mission_time_s"] for p in served["points"]]
        assert front["y"] == [p["objectives"]["energy_j"] for p in served["points"]]
        k = served["knee"]
        assert knee["x"] == [k["objectives"]["mission_time_s"]] and "knee" in knee["name"]
        assert f"{served['count']} trials on the front" in page.text_content("#pf-summary")
        # Another pair of objectives on the axes.
        page.select_option("#pf-y", "2")
        page.wait_for_function(
            "(v) => document.getElementById('plot-pareto').data[0].y[0] === v",
            arg=served["points"][0]["objectives"]["mean_swl_db"],
        )
        # Save the knee (writing needs a key).
        _paste_key(page, keys.raw["owner"])
        page.click("#pf-save")
        page.wait_for_function(
            "document.querySelector('#pf-msg').textContent.startsWith('saved as controller')"
        )
        name = f"study-{sid}-trial-{k['trial_number']}"
        ctrls = httpx.get(f"{base}{API}/controllers?source=user", headers=keys.reader).json()["data"]
        saved = next(c for c in ctrls if c["name"] == name)
        assert saved["gains"] == k["gains"] and saved["study_id"] == sid
        page.assert_clean()
