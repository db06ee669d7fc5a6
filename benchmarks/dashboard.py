"""Dashboard time to first chart on a study of 100,000 trials (issue 17, "Numbers").

The same PostgreSQL set-up as `benchmarks/api.py` (a fresh database, the real schema, one completed
study whose 100,000 trials are bulk-inserted with COPY, the API under uvicorn in its own process),
then Debian's Chromium (Playwright, the flags of `tests/browser.py`) opens the study's URL
(`/dashboard#/studies/ID/convergence`) with the key in session storage, and measures in the page,
from navigation start (`performance.now()`, checked every animation frame):

- `time_to_first_chart_ms`: the convergence chart holds its traces (best so far and every trial);
- `time_to_interactive_ms`: the convergence and decomposition charts and the 15 gains are shown;
- `reload_time_to_first_chart_ms`: the same tab reloaded (plotly.js from the browser's caches);
- `first_chart_ms`: the issue's figure, the same as `time_to_first_chart_ms` (median of the warm loads);
- `trial_table_p95_ms`: the trial table in that page, from a click (a column header: sort; next;
  a page number typed: a deep page) to its new rows in the DOM, p95 over `--table-actions` clicks.

The study page draws its convergence and decomposition charts itself (`api/dashboard/chart.js`)
and loads plotly.js only when a chart that needs it is shown (the parallel coordinates, further
down), so the first chart no longer waits for plotly.js to be compiled (2-4 s here).

The first load (`cold`: the server's curve cache is empty) is reported, and the median of the
following loads (a fresh browser context each, so nothing is cached in the page). Target: first
chart under 1 s. For scale, `plotly_only_first_chart_ms`: an empty page that loads the same plotly.js
and draws a 2-point chart (compiling the 4.8 MB bundle is the floor of any page that uses it).
Writes `benchmarks/results/dashboard.json`.

Run: `.venv/bin/python benchmarks/dashboard.py [--trials 100000] [--loads 5] [--table-actions 60]`
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import random
import statistics
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
# This file is in `benchmarks/`: drop that folder from the path so `import api` finds the package.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]
sys.path.insert(0, str(ROOT))

RESULTS = ROOT / "benchmarks" / "results" / "dashboard.json"
FIRST_CHART = """() => { const d = document.getElementById('plot-convergence');
  const drawn = d && d.data && d.data.length >= 2 && d.data.every((t) => (t.x || []).length > 0);
  return drawn ? performance.now() : false; }"""
INTERACTIVE = """() => { const c = document.getElementById('plot-convergence');
  const b = document.getElementById('plot-decomposition');
  const ok = (d) => d && d.data && d.data.length && d.data.every((t) => (t.x || []).length > 0);
  const gains = document.querySelectorAll('#gains-table tbody tr').length === 15;
  return ok(c) && ok(b) && gains ? performance.now() : false; }"""


def _bench_api() -> Any:
    """`benchmarks/api.py` as a module (its database set-up and server start), on its own database."""
    spec = importlib.util.spec_from_file_location("bench_api", ROOT / "benchmarks" / "api.py")
    assert spec and spec.loader
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    mod.DB_NAME = os.environ.get("HUSHTUNE_BENCH_DB", "hushtune_bench_dashboard")
    return mod


def load_once(browser: Any, base: str, key: str, study_id: int) -> tuple[float, float, int, float]:
    """One page load in a fresh context, then a reload.

    Returns (first chart ms, interactive ms, trial points drawn, first chart ms of the reload).
    """
    context = browser.new_context(viewport={"width": 1280, "height": 900})
    try:
        page = context.new_page()
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.add_init_script(f"sessionStorage.setItem('hushtune.key', {json.dumps(key)})")
        page.goto(f"{base}/dashboard#/studies/{study_id}/convergence")
        first = float(page.wait_for_function(FIRST_CHART, polling="raf", timeout=60_000).json_value())
        ready = float(page.wait_for_function(INTERACTIVE, polling="raf", timeout=60_000).json_value())
        # Trials drawn: the grey dots and the aborted flights' crosses (not the best-so-far steps).
        points = int(
            page.evaluate(
                "document.getElementById('plot-convergence').data"
                ".filter((t) => /^(each trial|aborted)/.test(t.name)).reduce((n, t) => n + t.x.length, 0)"
            )
        )
        # A reload in the same tab: the browser's HTTP and compiled-code caches now hold plotly.js.
        page.reload()
        again = float(page.wait_for_function(FIRST_CHART, polling="raf", timeout=60_000).json_value())
        if errors:
            raise RuntimeError(f"page errors: {errors}")
        return first, ready, points, again
    finally:
        context.close()


# One table action, timed in the page: from the click to the table body's new rows.
TABLE_ACTION = """async ([kind, arg]) => {
  const body = document.querySelector('#trials-table tbody');
  const t0 = performance.now();
  await new Promise((done) => {
    const mo = new MutationObserver(() => { mo.disconnect(); done(); });
    mo.observe(body, { childList: true });
    const next = document.querySelector('#tt-next'), go = document.querySelector('#tt-goto');
    if (kind === 'sort') document.querySelector(`#trials-table th[data-sort='${arg}']`).click();
    else if (kind === 'next' && !next.disabled) next.click();
    else { go.value = String(arg || 1); go.dispatchEvent(new Event('change')); }
  });
  return performance.now() - t0; }"""
SORTABLE = ("number", "status", "cost", "mission_time", "final_distance", "attitude_oscillation",
            "thrust_oscillation", "completion", "overshoot", "power", "noise", "no_movement",
            "elapsed_s", "abort_reason")  # fmt: skip


def table_latencies(browser: Any, base: str, key: str, study_id: int, n_trials: int, n: int) -> list[float]:
    """ms from a click in the trial table to its new rows, for `n` clicks (sorts, next, deep pages)."""
    context = browser.new_context(viewport={"width": 1280, "height": 900})
    try:
        page = context.new_page()
        page.add_init_script(f"sessionStorage.setItem('hushtune.key', {json.dumps(key)})")
        page.goto(f"{base}/dashboard#/studies/{study_id}/convergence")
        rows = "document.querySelectorAll('#trials-table tbody tr').length === 50"
        page.wait_for_function(rows, timeout=60_000)
        rng = random.Random(3)
        pages = math.ceil(n_trials / 50)
        times = []
        for k in range(n):
            if k % 3 == 0:
                action = ["sort", SORTABLE[(k // 3) % len(SORTABLE)]]
            elif k % 3 == 1:
                action = ["goto", rng.randrange(1, pages + 1)]
            else:
                action = ["next", None]
            times.append(float(page.evaluate(TABLE_ACTION, action)))
        return times
    finally:
        context.close()


def plotly_floor(browser: Any, base: str) -> float:
    """ms to a trivial 2-point chart on an empty page with the same plotly.js: the floor of any page."""
    context = browser.new_context()
    try:
        page = context.new_page()
        page.goto(f"{base}/health")  # same origin as the bundle, nothing else loaded
        ms = page.evaluate(
            """(src) => new Promise((ok) => {
                 const t0 = performance.now(), s = document.createElement('script');
                 s.src = src;
                 s.onload = () => {
                   const d = document.createElement('div');
                   document.body.append(d);
                   Plotly.newPlot(d, [{x: [1, 2], y: [1, 2]}]).then(() => ok(performance.now() - t0));
                 };
                 document.head.append(s); })""",
            f"{base}/dashboard/static/plotly.min.js",
        )
        return float(ms)
    finally:
        context.close()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=100_000)
    ap.add_argument("--loads", type=int, default=5, help="warm loads after the first (cold) one")
    ap.add_argument("--table-actions", type=int, default=60, help="timed clicks in the trial table")
    args = ap.parse_args()

    from playwright.sync_api import sync_playwright

    from tests.browser import CHROMIUM_ARGS, chromium_path

    path = chromium_path()
    if path is None:
        print("Debian's chromium is not installed (apt-get install chromium)", file=sys.stderr)
        return 2
    bench = _bench_api()
    url = bench.fresh_database()
    study_id, key = bench.populate(url, args.trials)
    port = bench.free_port()
    server = bench.start_server(url, port)
    base = f"http://127.0.0.1:{port}"
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=path, headless=True, args=CHROMIUM_ARGS)
            try:
                cold = load_once(browser, base, key, study_id)
                warm = [load_once(browser, base, key, study_id) for _ in range(args.loads)]
                floor = [plotly_floor(browser, base) for _ in range(3)]
                table = table_latencies(browser, base, key, study_id, args.trials, args.table_actions)
            finally:
                browser.close()
    finally:
        server.terminate()
        server.wait(timeout=30)
    results: dict[str, Any] = {
        "time_to_first_chart_ms": round(statistics.median(w[0] for w in warm), 1),
        "time_to_interactive_ms": round(statistics.median(w[1] for w in warm), 1),
        "cold_time_to_first_chart_ms": round(cold[0], 1),
        "cold_time_to_interactive_ms": round(cold[1], 1),
        "max_time_to_first_chart_ms": round(max(w[0] for w in warm), 1),
        "reload_time_to_first_chart_ms": round(statistics.median(w[3] for w in warm), 1),
        "plotly_only_first_chart_ms": round(statistics.median(floor), 1),
        "first_chart_ms": round(statistics.median(w[0] for w in warm), 1),
        "trial_table_p95_ms": round(sorted(table)[max(0, math.ceil(0.95 * len(table)) - 1)], 1),
        "trial_table_median_ms": round(statistics.median(table), 1),
        "table_actions": len(table),
        "loads": args.loads,
        "trials_stored": args.trials,
        "trial_points_drawn": cold[2],
        "database": "postgresql",
        "browser": "Debian chromium (headless, Playwright)",
        "target": "time_to_first_chart_ms < 1000; trial_table_p95_ms <= 50",
    }
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(results, indent=2) + "\n")
    width = max(len(k) for k in results)
    for k, v in results.items():
        print(f"{k:<{width}}  {v}")
    ok = results["time_to_first_chart_ms"] < 1000 and cold[0] < 1000 and results["trial_table_p95_ms"] <= 50
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
