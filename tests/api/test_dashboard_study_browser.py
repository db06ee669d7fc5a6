"""The study page in a real browser (Debian's Chromium via Playwright) against a live embedded server.

Seeded: a completed study of 2,400 trials whose cost depends on two gains (kp_pos strongly, kd_att
weakly), with aborted flights (penalty costs and abort reasons), failed and pending trials, and a
stored baseline. Checked against the seeded rows: the trial table sorts, filters and pages as
Python does; CSV and JSON exports download exactly the filtered rows; aborted flights are flagged
in the table and drawn with their own marker; a row click and a dot click show that trial's gains;
the convergence chart zooms; the parallel coordinates and the importances render with data and
units; nothing overflows at 420 px; the console stays clean. Screenshots at 1280 and 420 px go to
the test's tmp dir (and to ``$HUSHTUNE_SHOTS_DIR`` when set).
"""

from __future__ import annotations

import csv
import datetime as dt
import json
import math
import random
import shutil
from pathlib import Path
from typing import Any

import httpx
import pytest
from sqlalchemy import update

from api.app import create_app
from hushtune.names import GAIN_NAMES, TERM_NAMES
from services.store.db import Store
from services.store.models import Study, Trial
from tests.api.conftest import MINIMAL_SPEC, Keys
from tests.api.helpers import GAINS, live_api, store_baseline
from tests.api.test_dashboard_browser import Shots, _data, _no_overflow, _wait_drawn
from tests.browser import BrowserPage

N = 2400
REASONS = ("attitude_divergence", "altitude_divergence", "no_progress_first_waypoint")


def _seed(store: Store, study_id: int) -> list[dict[str, Any]]:
    """Write the trials; return them as plain rows (the test's truth)."""
    rng = random.Random(21)
    t0 = dt.datetime(2026, 1, 1, tzinfo=dt.UTC)
    rows: list[dict[str, Any]] = []
    for i in range(N):
        u = [rng.random() for _ in GAIN_NAMES]
        gains = [g * (0.5 + x) for g, x in zip(GAINS, u, strict=True)]
        status = "complete" if i % 97 else ("failed" if i % 2 else "pending")
        reason = rng.choice(REASONS) if status == "complete" and rng.random() < 0.08 else None
        cost: float | None = 60.0 * math.exp(2.5 * u[0] + 0.8 * u[8] + 0.05 * rng.random()) + 5000.0 * (
            reason is not None
        )
        if status == "failed":
            cost = 1e5
        if status == "pending":
            cost = None
        shares = [rng.random() for _ in TERM_NAMES]
        terms = {
            t: (cost * s / sum(shares) if status == "complete" and cost else None)
            for t, s in zip(TERM_NAMES, shares, strict=True)
        }
        rows.append(
            dict(
                number=i,
                status=status,
                cost=cost,
                abort_reason=reason,
                gains=gains,
                elapsed_s=0.5 * (i + 1) if cost else None,
                **terms,
            )
        )
    with store.transaction(write=True) as s:
        for r in rows:
            s.add(
                Trial(
                    study_id=study_id, generation=r["number"] // 40, seed=0, attempts=1, created_at=t0,
                    error="worker lost twice" if r["status"] == "failed" else None,
                    completed_at=t0 + dt.timedelta(seconds=r["number"]) if r["cost"] else None,
                    eval_wall_time_s=0.02 if r["status"] == "complete" else None, mission_time_s=60.0, **r,
                )
            )  # fmt: skip
        done = [r for r in rows if r["status"] == "complete"]
        best = min(done, key=lambda r: (r["cost"], r["number"]))
        s.flush()
        best_id = s.query(Trial.id).filter_by(study_id=study_id, number=best["number"]).scalar()
        s.execute(
            update(Study)
            .where(Study.id == study_id)
            .values(
                status="completed", n_complete=len(done), n_failed=sum(r["status"] == "failed" for r in rows),
                next_number=N, best_trial_id=best_id, best_cost=best["cost"], active_seconds=0.5 * N,
            )
        )  # fmt: skip
    return rows


def _ref(rows: list[dict[str, Any]], sort: str, keep: Any = lambda r: True) -> list[int]:
    name, desc = sort.lstrip("-"), sort.startswith("-")
    chosen = [r for r in rows if keep(r)]
    valued = sorted(
        (r for r in chosen if r[name] is not None), key=lambda r: (r[name], r["number"]), reverse=desc
    )
    return [r["number"] for r in valued] + sorted(r["number"] for r in chosen if r[name] is None)


def _table(page: BrowserPage) -> list[list[str]]:
    return page.eval_on_selector_all(
        "#trials-table tbody tr",
        "rs => rs.map((r) => [r.dataset.number, r.className, ...[...r.cells].map((c) => c.textContent)])",
    )


def _wait_table(page: BrowserPage, first: int) -> None:
    page.wait_for_function(
        "(n) => { const r = document.querySelector('#trials-table tbody tr');"
        " return r && r.dataset.number === String(n); }",
        arg=first,
        timeout=20_000,
    )


def _download(page: BrowserPage, button: str, tmp: Path) -> Path:
    with page.expect_download() as info:
        page.click(button)
    path = tmp / info.value.suggested_filename
    info.value.save_as(path)
    return path


@pytest.mark.slow
def test_study_page_table_exports_and_insights_in_chromium(  # type: ignore[no-untyped-def]
    settings, store, keys: Keys, page: BrowserPage, tmp_path: Path
) -> None:
    app = create_app(settings, store)
    with live_api(app) as base:
        r = httpx.post(
            f"{base}/api/v1/studies",
            json={**MINIMAL_SPEC, "name": "table", "budget": {"max_evaluations": N}},
            headers=keys.owner,
        )
        sid = int(r.json()["id"])
        rows = _seed(store, sid)
        store_baseline(store, sid)
        # Trial 7 is an evaluation-cache hit: it copied trial 3's flight.
        with store.transaction(write=True) as s:
            id3 = s.query(Trial.id).filter_by(study_id=sid, number=3).scalar()
            s.execute(update(Trial).where(Trial.study_id == sid, Trial.number == 7).values(cached_from=id3))
        by_number = {r["number"]: r for r in rows}
        aborted = [r for r in rows if r["abort_reason"]]
        shots = Shots(page, tmp_path)
        page.add_init_script(f"sessionStorage.setItem('hushtune.key', {json.dumps(keys.raw['owner'])})")
        page.goto(f"{base}/dashboard#/studies/{sid}/convergence")

        # Convergence: every complete trial drawn; the aborted ones with their own marker.
        _wait_drawn(page, "plot-convergence", 3)
        traces = {t["name"].split(" (")[0]: t for t in _data(page, "plot-convergence")}
        assert traces["aborted flight"]["n"] == len(aborted)
        assert sorted(traces["aborted flight"]["y"]) == sorted(r["cost"] for r in aborted)
        assert traces["each trial"]["n"] + len(aborted) == sum(r["status"] == "complete" for r in rows)
        # A click on a dot shows that trial's gains (the handler a click on the 6th grey dot runs).
        dot = page.evaluate(
            "(() => { const el = document.getElementById('plot-convergence');"
            " el.pick(0, 5); return el.data[0].customdata[5]; })()"
        )
        page.wait_for_function(f"document.querySelector('#gains-of').textContent.startsWith('trial {dot} ')")
        # Zoom: drag a box over the left half, then double-click back to the whole study.
        box = page.locator("#plot-convergence svg .hit").bounding_box()
        assert box is not None
        page.mouse.move(box["x"] + 10, box["y"] + 10)
        page.mouse.down()
        page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] - 10, steps=5)
        page.mouse.up()
        zoomed = page.evaluate("document.getElementById('plot-convergence').layout.xaxis.range")
        assert zoomed[1] < N * 0.6, zoomed
        page.locator("#plot-convergence svg .hit").dblclick()
        assert page.evaluate("document.getElementById('plot-convergence').layout.xaxis.range")[1] >= N

        # The table: first page by number, then sorted by clicking a header (twice: descending).
        _wait_table(page, 0)
        assert len(_table(page)) == 50 and f"of {N:,}" in page.text_content("#tt-page")
        status = {int(t[0]): t[3] for t in _table(page)}
        assert status[7].endswith("↺ cached") and "cached" not in status[3] + status[8]
        assert f"id {id3}" in page.get_attribute("#trials-table tbody tr[data-number='7'] td.status", "title")
        header = page.eval_on_selector_all("#trials-table th", "hs => hs.map((h) => h.textContent)")
        assert "cost" in header and "abort reason" in header and "at [s]" in header
        page.click("#trials-table th[data-sort='noise']")
        _wait_table(page, _ref(rows, "noise")[0])
        page.click("#trials-table th[data-sort='noise']")
        _wait_table(page, _ref(rows, "-noise")[0])
        assert [int(t[0]) for t in _table(page)] == _ref(rows, "-noise")[:50]
        # Paging: next page, then the last page by number.
        page.click("#tt-next")
        _wait_table(page, _ref(rows, "-noise")[50])
        page.fill("#tt-goto", "48")
        page.dispatch_event("#tt-goto", "change")
        _wait_table(page, _ref(rows, "-noise")[47 * 50])
        assert [int(t[0]) for t in _table(page)] == _ref(rows, "-noise")[47 * 50 :]
        assert page.is_disabled("#tt-next")

        # Filters: aborted flights with a cost bound and a reason, sorted by cost descending.
        page.click("#trials-table th[data-sort='cost']")
        page.click("#trials-table th[data-sort='cost']")
        page.select_option("#tt-show", "aborted")
        page.fill("#tt-cost-max", "5400")
        page.fill("#tt-reason", "ALTITUDE")

        def keep(r: dict[str, Any]) -> bool:
            return r["abort_reason"] == "altitude_divergence" and r["cost"] <= 5400

        want = _ref(rows, "-cost", keep)
        assert want
        _wait_table(page, want[0])
        shown = _table(page)
        assert [int(t[0]) for t in shown] == want[:50]
        assert all("aborted" in t[1] and "⚠ altitude_divergence" in t for t in shown)
        assert f"of {len(want):,}" in page.text_content("#tt-page")
        # The URL holds the table's state: reloaded (or opened from a bookmark), the same page shows.
        assert all(p in page.url for p in ("sort=-cost", "show=aborted", "cost_max=5400", "reason=ALTITUDE"))
        page.reload()
        _wait_table(page, want[0])
        assert [int(t[0]) for t in _table(page)] == want[:50]
        assert page.input_value("#tt-show") == "aborted" and page.input_value("#tt-reason") == "ALTITUDE"
        assert page.input_value("#tt-cost-max") == "5400"
        # A row click shows that trial's gains.
        page.click(f"#trials-table tbody tr[data-number='{want[0]}']")
        page.wait_for_function(
            f"document.querySelector('#gains-of').textContent.startsWith('trial {want[0]} ')"
        )
        gains = page.eval_on_selector_all(
            "#gains-table tbody tr", "rs => rs.map((r) => Number(r.cells[3].textContent))"
        )
        assert gains == pytest.approx(by_number[want[0]]["gains"], rel=1e-5)
        shots.take("study-table")

        # Exports: the filtered rows in the table's order, every column.
        path = _download(page, "#tt-csv", tmp_path)
        with path.open() as f:
            got = list(csv.DictReader(f))
        assert path.name == f"study-{sid}-trials.csv" and [int(x["number"]) for x in got] == want
        for x in got:
            assert [float(x[g]) for g in GAIN_NAMES] == by_number[int(x["number"])]["gains"]
            assert (
                float(x["cost"]) == by_number[int(x["number"])]["cost"]
                and x["abort_reason"] == "altitude_divergence"
            )
        records = json.loads(_download(page, "#tt-json", tmp_path).read_text())
        assert [x["number"] for x in records] == want
        assert all(list(x["gains"].values()) == by_number[x["number"]]["gains"] for x in records)
        page.wait_for_function("document.querySelector('#tt-msg').textContent.startsWith('exported')")
        # An empty range is named next to the filters, not sent (the API would answer 422).
        page.fill("#tt-cost-min", "6000")
        page.wait_for_function("document.querySelector('#tt-msg').textContent.includes('at least')")
        page.fill("#tt-cost-min", "")
        page.select_option("#tt-show", "")
        page.fill("#tt-cost-max", "")
        page.fill("#tt-reason", "")
        _wait_table(page, _ref(rows, "-cost")[0])

        # Parallel coordinates and importances, drawn once scrolled to.
        page.locator("#insights").scroll_into_view_if_needed()
        page.wait_for_function(
            "() => { const d = document.getElementById('plot-parcoords');"
            " return d.data && d.data[0] && d.data[0].dimensions; }",
            timeout=60_000,
        )
        dims = page.evaluate(
            "document.getElementById('plot-parcoords').data[0].dimensions"
            ".map((d) => [d.label, d.values.length])"
        )
        assert (
            len(dims) == 16
            and dims[0] == ["kp_pos [1/s]", 500]
            and all("[" in label for label, _ in dims[:15])
        )
        assert dims[-1][0].startswith("cost")
        _wait_drawn(page, "plot-importances")
        imp = _data(page, "plot-importances")[0]
        ranked = page.evaluate("document.getElementById('plot-importances').data[0].y")
        assert len(ranked) == 15 and ranked[0] == "kp_pos" and sum(imp["x"]) == pytest.approx(100.0)
        assert "explain" in page.text_content("#imp-msg")
        page.wait_for_timeout(500)
        page.locator("#insights").screenshot(path=str(shots.dir / "insights-1280.png"))
        shots.names.append("insights-1280.png")
        if shots.extra:
            shutil.copy(shots.dir / "insights-1280.png", Path(shots.extra) / "insights-1280.png")
        page.evaluate("window.scrollTo(0, 0)")
        shots.take("study-page")

        # 420 px: nothing wider than the viewport; the table scrolls inside its box.
        page.set_viewport_size({"width": 420, "height": 900})
        page.reload()  # the same URL: a fresh page at the new width (the table still by cost, descending)
        _wait_drawn(page, "plot-convergence", 3)
        _wait_table(page, _ref(rows, "-cost")[0])
        page.locator("#insights").scroll_into_view_if_needed()
        _wait_drawn(page, "plot-importances")
        page.wait_for_function(
            "() => { const d = document.getElementById('plot-parcoords'); return d.data && d.data[0]; }"
        )
        _no_overflow(page, "study page")
        page.evaluate("window.scrollTo(0, 0)")
        shots.take("study-page")
        page.problems[:] = [p for p in page.problems if not p.endswith("(net::ERR_ABORTED)")]
        page.assert_clean()
    assert all((shots.dir / n).stat().st_size > 10_000 for n in shots.names)
