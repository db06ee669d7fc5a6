"""The CLI and the API report the same best and the same baseline (`services.studies.results`).

Independent truth for the numbers: the baseline is the warm start flown by `sim.engine.evaluate`
on the study's scenario with the stored seed, whatever the study's seeding.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from fastapi.testclient import TestClient

from hushtune.names import TERM_NAMES
from services.cli import main
from services.cli.tune import report_data
from services.store.db import Store
from tests.api.conftest import MINIMAL_SPEC, Keys
from tests.api.helpers import add_trials, store_baseline

API = "/api/v1"
ROOT = Path(__file__).resolve().parents[2]


def _api_baseline(best: dict) -> dict:
    terms = {t["term"]: t["baseline"] for t in best["terms"]}
    return {
        "baseline": best["baseline"],
        "baseline_seed": best["baseline_seed"],
        "baseline_status": best["baseline_status"],
        "baseline_note": best["baseline_note"],
        "baseline_cost": best["baseline_cost"],
        "baseline_terms": None if best["baseline"] is None else {n: terms[n] for n in TERM_NAMES},
    }


BASELINE_KEYS = ("baseline", "baseline_seed", "baseline_status", "baseline_note", "baseline_cost")


def _cli_baseline(data: dict) -> dict:
    return {k: data[k] for k in (*BASELINE_KEYS, "baseline_terms")}


@pytest.mark.parametrize("stored", [True, False])
def test_cli_and_api_print_the_same_best_and_baseline(
    client: TestClient,
    store: Store,
    keys: Keys,
    db_url: str,
    capsys: pytest.CaptureFixture[str],
    stored: bool,
) -> None:
    sid = client.post(f"{API}/studies", json=MINIMAL_SPEC, headers=keys.owner).json()["id"]
    add_trials(store, sid, [300.0, 150.0, 200.0], status="completed")
    if stored:
        store_baseline(store, sid, seed=2)
    best = client.get(f"{API}/studies/{sid}/best", headers=keys.reader).json()
    cli = report_data(store, sid)
    assert _cli_baseline(cli) == _api_baseline(best)
    assert (cli["best_cost"], cli["best_trial"]) == (best["cost"], best["trial_number"])
    assert cli["best_terms"] == {t["term"]: t["best"] for t in best["terms"] if t["term"] != "total"}
    # `hushtune studies show` reads the same result.
    assert main(["studies", "show", str(sid), "--db", db_url, "--json"]) == 0
    shown = json.loads(capsys.readouterr().out)
    assert shown["baseline"]["baseline_cost"] == best["baseline_cost"]
    assert main(["studies", "show", str(sid), "--db", db_url]) == 0
    text = capsys.readouterr().out
    assert ("baseline not evaluated yet" in text) is (not stored)
    if stored:
        import sim.engine
        from sim.gains import named_gains
        from sim.params import Scenario

        manual = np.asarray([named_gains("manual")])
        direct = sim.engine.evaluate(manual, Scenario.default(), np.asarray([2]))[0]
        assert best["baseline_cost"] == direct.cost and best["baseline"] == "warm_start"


@pytest.mark.slow
def test_per_trial_seeding_baseline_is_equal_and_constant_from_first_trial_to_end(
    client: TestClient, store: Store, keys: Keys, db_url: str, tmp_path: Path
) -> None:
    """`hushtune tune` runs a per-trial-seeded turbulent study; the API is polled all along."""
    spec = {
        "name": "per-trial",
        "algorithm": "gwo",
        "settings": {"population": 4},
        "mission": "training_composite",
        "warm_start": "manual",
        "turbulence": {"enabled": True, "seeding": "per_trial"},
        "budget": {"max_evaluations": 12},
        "seed": 5,
    }
    path = tmp_path / "spec.json"
    path.write_text(json.dumps(spec))
    env = {**os.environ, "PYTHONPATH": str(ROOT), "NUMBA_NUM_THREADS": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "services.cli", "tune", "--spec", str(path), "--db", db_url, "--json",
         "--workers", "1"],
        cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    seen: list[tuple[int, dict, dict]] = []
    stop = threading.Event()

    def poll() -> None:
        while not stop.is_set():
            studies = client.get(f"{API}/studies", headers=keys.reader).json()["data"]
            for s in studies:
                done = s["progress"]["evaluations_done"]
                r = client.get(f"{API}/studies/{s['id']}/best", headers=keys.reader)
                if done > 0 and r.status_code == 200:
                    seen.append((done, _api_baseline(r.json()), _cli_baseline(report_data(store, s["id"]))))
            time.sleep(0.1)

    poller = threading.Thread(target=poll, daemon=True)
    poller.start()
    try:
        out, err = proc.communicate(timeout=600)
    finally:
        stop.set()
        poller.join(timeout=30)
    assert proc.returncode == 0, err
    final = json.loads(out)
    sid = final["study_id"]
    end = _api_baseline(client.get(f"{API}/studies/{sid}/best", headers=keys.reader).json())
    assert _cli_baseline(final) == end  # the table `hushtune tune` printed
    assert end["baseline_status"] == "evaluated"
    assert seen and min(d for d, _, _ in seen) <= 4  # observed from the first generation on
    for _, api_view, cli_view in seen:
        assert api_view == cli_view == end
    # The baseline is the warm start flown with trial 0's seed (not the best trial's).
    url = f"{API}/studies/{sid}/trials?fields=number,seed&limit=100"
    trials = client.get(url, headers=keys.reader).json()
    seeds = {t["number"]: t["seed"] for t in trials["data"]}
    assert len(set(seeds.values())) > 1 and end["baseline_seed"] == seeds[0]
    import sim.engine
    from sim.gains import named_gains
    from sim.params import Scenario

    with store.transaction() as s:
        from services.store import queries

        scenario = queries.get_study(s, sid).scenario
    direct = sim.engine.evaluate(
        np.asarray([named_gains("manual")]), Scenario.from_dict(scenario), np.asarray([seeds[0]])
    )[0]
    assert end["baseline_cost"] == direct.cost
