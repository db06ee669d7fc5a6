"""The dashboard's Compare EDF, Campaigns, New-study form, notes, side-by-side replay and live progress,
in a real browser (Debian's Chromium via Playwright) against a live embedded server.

Independent truths: the EDF of a study is the sorted costs its trials were seeded with, at heights
i/n; the campaign's tables are what `hushtune reproduce` printed (run for real, through the study
service) with the paper's printed numbers; the form's study is the spec the API stored; the
difference map is the cell-by-cell difference of the two noise maps the API serves; the live line
and the convergence chart follow a real study run by a real scheduler on a real local pool.
Screenshots at 1280 and 420 px (no horizontal overflow) go to the test's tmp dir and to
``$HUSHTUNE_SHOTS_DIR`` when set.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import httpx
import pytest

from api.app import create_app
from api.settings import ApiSettings
from hushtune.names import ALGORITHMS
from sim.gains import named_gains
from tests.api.conftest import MINIMAL_SPEC, Keys
from tests.api.flow import running_scheduler, wait_for
from tests.api.helpers import add_trials, live_api, post_study
from tests.api.routes.test_paper_tables import run_reproduce
from tests.api.test_dashboard_browser import Shots, _costs, _data, _no_overflow, _wait_drawn
from tests.browser import BrowserPage

API = "/api/v1"


def _expected_failures(page: BrowserPage, *statuses: int) -> None:
    """Drop the console lines Chromium writes for answers the test provoked on purpose (a 422 of the
    form, a 404 probe) and for requests cut short on purpose; anything else stays a problem."""
    pattern = re.compile(r"status of ({}) ".format("|".join(map(str, statuses))))
    page.problems[:] = [
        p for p in page.problems if not pattern.search(p) and not p.endswith("(net::ERR_ABORTED)")
    ]


def _submit_for_error(page: BrowserPage, field: str, words: str) -> None:
    """Submit the New-study form and wait for ``words`` in the error box of ``field``."""
    page.click("#nw-submit")
    page.wait_for_function(
        "([f, w]) => document.querySelector(`[data-for=${f}]`).textContent.includes(w)", arg=[field, words]
    )


def _paste_key(page: BrowserPage, key: str) -> None:
    page.fill("#apikey", key)
    page.click("#keyform button[type=submit]")
    page.wait_for_function("document.querySelector('#whoami').textContent.startsWith('using key')")


@pytest.mark.slow
def test_compare_edf_campaigns_form_and_notes_in_chromium(  # type: ignore[no-untyped-def]
    db_url, store, keys: Keys, page: BrowserPage, tmp_path: Path, capsys
) -> None:
    campaign, printed = run_reproduce(db_url, capsys)
    settings = ApiSettings(database_url=db_url, api_public_read=True, api_sse_interval_s=0.2)
    app = create_app(settings, store)
    wide, narrow = _costs(), [300.0, 120.0, 150.0, 90.0, 95.0, 250.0, 80.0]
    shots = Shots(page, tmp_path)
    with live_api(app) as base:
        h = keys.owner

        a = post_study(base, {**MINIMAL_SPEC, "name": "wide", "budget": {"max_evaluations": len(wide)}}, h)
        add_trials(store, a, wide, status="completed")
        b = post_study(base, {**MINIMAL_SPEC, "name": "narrow", "budget": {"max_evaluations": 30}}, h)
        add_trials(store, b, narrow, status="completed")

        # --- Compare: an EDF per ticked study, exactly its sorted costs at heights i/n, log x.
        page.goto(f"{base}/dashboard#/compare/{a},{b}")
        _wait_drawn(page, "plot-edf", 2)
        edf = _data(page, "plot-edf")
        for trace, costs in zip(edf, (wide, narrow), strict=True):
            n = len(costs)
            assert trace["x"] == sorted(costs) and trace["y"] == pytest.approx(
                [(i + 1) / n for i in range(n)]
            )
            assert f"{n} trials" in trace["name"]
        lay = page.evaluate("document.getElementById('plot-edf').layout")
        assert lay["xaxis"]["type"] == "log"  # the costs span more than three decades
        assert "dimensionless" in lay["xaxis"]["title"]["text"] and "[0-1]" in lay["yaxis"]["title"]["text"]
        shots.take("compare-edf")

        # --- Campaigns: the list, then the reproduce campaign's studies and Tables 4-7.
        page.goto(f"{base}/dashboard#/campaigns")
        page.wait_for_function("document.querySelectorAll('#cp-table tbody tr.link').length === 1")
        assert "Tables 4-7" in page.text_content("#cp-table tbody")
        shots.take("campaigns")
        page.click("#cp-table tbody tr.link")
        page.wait_for_function("document.querySelectorAll('#cp-tables table').length >= 4")
        assert page.evaluate("location.hash") == f"#/campaigns/{campaign}"
        tables = page.evaluate("document.getElementById('cp-text').textContent")
        served = httpx.get(f"{base}{API}/campaigns/{campaign}/paper-tables").json()
        assert tables == served["text"] and printed.startswith(tables)
        rows = page.eval_on_selector_all("#cp-studies tbody tr", "rs => rs.map((r) => r.textContent)")
        assert len(rows) == 2 and all("4/4" in r and "completed" in r for r in rows), rows
        t4 = page.eval_on_selector_all(
            "#cp-tables .captioned:first-child tbody tr",
            "rs => rs.map((r) => [...r.cells].map((c) => c.textContent))",
        )
        manual = next(r for r in t4 if r[0] == "manual gains")
        assert manual[2] == "218.2"  # the paper's manual training cost beside ours
        assert next(r for r in t4 if r[0] == "gwo")[2] == "167.6"
        captions = page.eval_on_selector_all("#cp-tables p.caption", "cs => cs.map((c) => c.textContent)")
        assert [c.split(" ·")[0] for c in captions] == ["Table 4", "Table 5", "Table 6", "Table 7"]
        shots.take("campaign")

        # --- New study: without a key the form says what it needs and sends nothing.
        page.goto(f"{base}/dashboard#/new")
        options = f"document.querySelectorAll('#nw-algorithm option').length === {len(ALGORITHMS)}"
        page.wait_for_function(options)
        assert "needs an API key with the write scope" in page.text_content("#nw-key")
        page.click("#nw-submit")
        page.wait_for_function("document.querySelector('#nw-msg').textContent.includes('nothing was sent')")
        shots.take("new-no-key")
        _paste_key(page, keys.raw["owner"])
        # A 422 puts the API's reason next to the field it names.
        page.fill("#nw-name", "")
        _submit_for_error(page, "name", "name:")
        for sel, value in (("#nw-name", "from-the-form"), ("#nw-budget", "20"), ("#nw-population", "50")):
            page.fill(sel, value)
        page.select_option("#nw-algorithm", "pso")
        _submit_for_error(page, "settings", "population")
        assert page.text_content("[data-for=name]") == ""
        assert "exceeds budget.max_evaluations (20)" in page.text_content("[data-for=settings]")
        population_label = page.evaluate(
            "document.querySelector('[data-for=settings]').parentElement.textContent"
        )
        assert "Population" in population_label  # next to the field it names
        shots.take("new-error")
        # study:ID takes that study's best gains; a study with no trial says so at the field.
        page.select_option("#nw-warm", "study")
        page.fill("#nw-warm-id", "99999")
        page.fill("#nw-population", "4")
        _submit_for_error(page, "warm_start", "99999")
        _expected_failures(page, 422, 404)
        # Success opens the new study's page; the API stored the spec the fields describe.
        page.fill("#nw-warm-id", str(b))
        page.select_option("#nw-mission", "unseen_test")
        page.fill("#nw-seed", "3")
        page.check("#nw-turb")
        page.click("#nw-submit")
        page.wait_for_function("/^#\\/studies\\/\\d+/.test(location.hash)")
        new_id = int(page.evaluate("location.hash").split("/")[2])
        page.wait_for_function(
            f"document.querySelector('#study-title').textContent.startsWith('Study {new_id}:')"
        )
        spec = httpx.get(f"{base}{API}/studies/{new_id}").json()["spec"]
        best_b = httpx.get(f"{base}{API}/studies/{b}/best").json()["gains"]
        assert (spec["name"], spec["algorithm"], spec["mission"], spec["seed"]) == (
            "from-the-form",
            "pso",
            "unseen_test",
            3,
        )
        assert spec["settings"] == {"population": 4} and spec["budget"]["max_evaluations"] == 20
        assert spec["turbulence"]["enabled"] is True
        assert spec["warm_start"] == pytest.approx(list(best_b.values()))

        # --- A note on the study, from its header.
        page.wait_for_selector("#study-note textarea")
        page.fill("#study-note textarea", f"from the form;\nwarm-started from study {b}")
        page.click("#study-note button")
        page.wait_for_function("document.querySelector('#study-note .good')")
        assert (
            httpx.get(f"{base}{API}/studies/{new_id}").json()["note"]
            == f"from the form;\nwarm-started from study {b}"
        )
        page.goto(f"{base}/dashboard#/studies/{b}")
        page.wait_for_function(f"document.querySelector('#study-title').textContent.startsWith('Study {b}:')")
        page.goto(f"{base}/dashboard#/studies/{new_id}")
        page.wait_for_function(
            "document.querySelector('#study-note textarea').value.startsWith('from the form')"
        )
        # No complete trial yet: said in words, and study b's gains are not left on show.
        page.wait_for_function(
            "document.querySelector('#best-table').textContent.includes('no complete trial yet')"
        )
        assert page.is_hidden("#gains-panel")
        page.wait_for_function("document.querySelector('#trials-table tbody').textContent === 'no trial yet'")
        # Its chart boxes say why they are empty (scrolled to: the insights draw once in view).
        assert "cost decomposition" in page.text_content("#plot-decomposition .plot-empty")
        page.locator("#insights").scroll_into_view_if_needed()
        page.wait_for_selector("#plot-parcoords .plot-empty")
        page.wait_for_selector("#plot-importances .plot-empty")
        assert "at least 32 complete trials" in page.text_content("#plot-importances")
        page.evaluate("window.scrollTo(0, 0)")
        shots.take("study-note")  # the whole page: header, note and the empty boxes' messages

        # --- A campaign not made by reproduce: its live summary, and why there are no paper tables.
        body = {"name": "mine", "cases": [2, 3], "algorithms": ["gwo"], "budget": {"max_evaluations": 8}}
        mine = httpx.post(f"{base}{API}/campaigns", json=body, headers=h).json()["id"]
        page.goto(f"{base}/dashboard#/campaigns/{mine}")
        page.wait_for_function(
            "document.querySelector('#cp-msg').textContent.includes('only campaigns made by')"
        )
        assert page.eval_on_selector_all("#cp-studies tbody tr", "rs => rs.length") == 2
        _expected_failures(page, 404)

        # --- 420 px: every new view fits.
        page.set_viewport_size({"width": 420, "height": 900})
        for route, ready in (
            (f"#/compare/{a},{b}", "plot-edf"),
            (f"#/campaigns/{campaign}", None),
            ("#/new", None),
            (f"#/studies/{new_id}", None),
        ):
            page.goto(f"{base}/dashboard{route}")
            if ready:
                _wait_drawn(page, ready, 2)
            else:
                page.wait_for_timeout(800)
            _no_overflow(page, route)
            shots.take(route.split("/")[1] + "-narrow")
        # A study with no finished trial yet answers 409 to /best (the study page asks for it).
        _expected_failures(page, 409)
        page.assert_clean()
    assert all((shots.dir / n).stat().st_size > 10_000 for n in shots.names)


@pytest.mark.slow
def test_side_by_side_replay_and_live_progress_in_chromium(  # type: ignore[no-untyped-def]
    settings, store, keys: Keys, page: BrowserPage, tmp_path: Path
) -> None:
    app = create_app(settings, store)
    shots = Shots(page, tmp_path)
    with live_api(app) as base:
        h = keys.owner
        manual_row = httpx.get(f"{base}{API}/controllers?source=manual", headers=h).json()["data"][0]
        manual = manual_row["id"]
        damped = named_gains("manual-damped")
        r = httpx.post(f"{base}{API}/controllers", json={"name": "damped", "gains": list(damped)}, headers=h)
        assert r.status_code == 201, r.text
        mine = r.json()["id"]
        page.add_init_script(f"sessionStorage.setItem('hushtune.key', {json.dumps(keys.raw['owner'])})")

        with running_scheduler(store):
            # --- Two controllers flown side by side, by URL.
            page.goto(f"{base}/dashboard#/replay/{manual},{mine}")
            page.wait_for_function("document.querySelector('#rp-controller').selectedOptions.length === 2")
            page.select_option("#rp-mission", "unseen_test")
            page.click("#rp-go")
            _wait_drawn(page, "plot-noisemap-diff", 3)
            for div, n in (
                ("plot-trajectory", 3),
                ("plot-groundtrack", 3),
                ("plot-attitude", 6),
                ("plot-power", 2),
            ):
                _wait_drawn(page, div, n)
                assert len(_data(page, div)) == n, div
            assert len(_data(page, "plot-swl")) == 2
            # The difference map is B - A of the two maps the API serves, cell by cell.
            evs = [
                httpx.get(f"{base}{API}/controllers/{c}/evaluations", headers=h).json()["data"][0]["id"]
                for c in (manual, mine)
            ]
            maps = [httpx.get(f"{base}{API}/evaluations/{e}/noise-map", headers=h).json() for e in evs]
            want = [
                [None if x is None or y is None else y - x for x, y in zip(ra, rb, strict=True)]
                for ra, rb in zip(maps[0]["spl_avg_db"], maps[1]["spl_avg_db"], strict=True)
            ]
            shown = page.evaluate("document.getElementById('plot-noisemap-diff').data[0].z")
            assert len(shown) == len(want) and any(v is not None for r in want for v in r)
            for rs, rw in zip(shown, want, strict=True):
                for vs, vw in zip(rs, rw, strict=True):
                    assert (vs is None and vw is None) or vs == pytest.approx(vw, abs=1e-9)
            # One table, one column per controller; the totals are the evaluations' costs.
            heads = page.eval_on_selector_all("#rp-terms thead th", "ts => ts.map((t) => t.textContent)")
            assert heads[1:] == [manual_row["name"], "damped"]
            totals = page.eval_on_selector_all("#rp-terms tr.total td", "ts => ts.map((t) => t.textContent)")
            costs = [httpx.get(f"{base}{API}/evaluations/{e}", headers=h).json()["cost"] for e in evs]
            assert [float(t) for t in totals[1:]] == pytest.approx(costs, abs=0.006)
            shots.take("replay-multi")

            # --- The controller's note, from the replay view.
            page.fill("#rp-notes > div:nth-child(2) textarea", "Kd_att 0.2: quieter hover")
            page.click("#rp-notes > div:nth-child(2) button")
            page.wait_for_function("document.querySelector('#rp-notes .good')")
            note = httpx.get(f"{base}{API}/controllers/{mine}", headers=h).json()["note"]
            assert note == "Kd_att 0.2: quieter hover"

            page.set_viewport_size({"width": 420, "height": 900})
            page.wait_for_timeout(500)
            _no_overflow(page, "replay with two controllers")
            shots.take("replay-multi")
            page.set_viewport_size({"width": 1280, "height": 900})

            # One controller by URL: the single replay, unchanged.
            page.goto(f"{base}/dashboard#/replay/{mine}")
            page.wait_for_function("document.querySelector('#rp-controller').selectedOptions.length === 1")
            assert page.input_value("#rp-controller") == str(mine)

            # --- Live progress: a real study, run by the scheduler while the page watches.
            spec = {
                **MINIMAL_SPEC,
                "name": "live",
                "settings": {"population": 4},
                "budget": {"max_evaluations": 160},
            }
            sid = post_study(base, spec, h)
            page.goto(f"{base}/dashboard#/studies/{sid}/convergence")
            page.wait_for_function(
                "document.querySelector('#live').textContent.startsWith('live: running')", timeout=60_000
            )
            first = _live_count(page)
            n0 = _trials_drawn(page)
            wait_for(lambda: _live_count(page) > first + 8, timeout=120)
            wait_for(lambda: _trials_drawn(page) > n0, timeout=120)
            assert _live_count(page) <= 160
            shots.take("live")
            wait_for(
                lambda: httpx.get(f"{base}{API}/studies/{sid}", headers=h).json()["status"] == "completed",
                180,
            )
            page.wait_for_function(
                "document.querySelector('#live').textContent.startsWith('finished')", timeout=30_000
            )
            assert _live_count(page) == 160
        _expected_failures(page, 409)
        page.assert_clean()


def _live_count(page: BrowserPage) -> int:
    """Evaluations done, as the live line says ("live: running · 12/160 evaluations · ...")."""
    m = re.search(r"(\d+)/\d+ evaluations", page.text_content("#live") or "")
    return int(m.group(1)) if m else -1


def _trials_drawn(page: BrowserPage) -> int:
    """Dots of the convergence chart's "each trial" trace."""
    return int(
        page.evaluate(
            "(() => { const d = document.getElementById('plot-convergence').data || [];"
            " const t = d.find((t) => (t.name || '').startsWith('each trial'));"
            " return t ? t.x.length : 0; })()"
        )
    )
