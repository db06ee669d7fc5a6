"""``hushtune evaluate`` re-flies a study's best and baseline bit for bit, from the study or the options.

The study is real (the scheduler, the local pool, the simulator) and deliberately non-default:
turbulence on with its own settings, per-trial seeding (so every trial has its own seed) and
changed cost weights. The stored costs are the truth the command must reproduce exactly.
"""

from __future__ import annotations

import json
from typing import Any

import pytest

from services.cli import main
from services.executors.local import LocalExecutor
from services.store import Store
from services.store.models import Study
from services.store.queries import best_trial
from services.studies.scheduler import Scheduler
from services.studies.service import create_study
from services.studies.testing import HOP, short_spec

TURBULENCE = {
    "enabled": True,
    "seeding": "per_trial",
    "settings": {"w20_knots": 25.0, "min_altitude_ft": 15.0},
}
WEIGHTS = {"noise": 2.5, "power": 0.5, "mission_time": 3.0}


def _evaluate(capsys: pytest.CaptureFixture[str], *args: str) -> dict[str, Any]:
    assert main(["evaluate", "--json", *args]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.mark.slow
def test_evaluate_reproduces_a_non_default_study(
    sqlite_url: str,
    sqlite_store: Store,
    local_pool: LocalExecutor,
    tmp_path,
    capsys,  # type: ignore[no-untyped-def]
) -> None:
    spec = short_spec(
        "repro", "random", n=6, batch=6, mission=HOP, turbulence=TURBULENCE, cost_weights=WEIGHTS
    )
    with sqlite_store.transaction(write=True) as s:
        sid = create_study(s, spec).id
    assert Scheduler(sqlite_store, local_pool).drive(sid) == "completed"
    with sqlite_store.transaction() as s:
        study = s.get(Study, sid)
        assert study is not None
        best = best_trial(s, sid)
        assert best is not None and best.cost is not None
        best_cost, best_seed, best_gains, best_number = best.cost, best.seed, list(best.gains), best.number
        baseline, key = dict(study.baseline or {}), study.scenario_key
    assert best_seed != spec["seed"]  # per-trial seeding: the seed is the trial's own, not the study's

    # The study's scenario and the best trial's seed, gains given: the stored cost exactly.
    out = _evaluate(
        capsys,
        "--scenario-of",
        f"study:{sid}",
        "--gains",
        json.dumps(best_gains),
        "--seed",
        str(best_seed),
        "--db",
        sqlite_url,
    )
    assert out["cost"] == best_cost and out["scenario_key"] == key
    # --trial best takes that seed and those gains from the study itself.
    assert (
        _evaluate(capsys, "--scenario-of", f"study:{sid}", "--trial", "best", "--db", sqlite_url)["cost"]
        == best_cost
    )
    # No trial: the baseline (warm start, trial 0's seed), as stored when the study first ran.
    out = _evaluate(capsys, "--scenario-of", f"study:{sid}", "--db", sqlite_url)
    assert out["cost"] == baseline["evaluation"]["cost"] and out["seed"] == baseline["seed"]

    # The same scenario spelled out as options resolves to the same scenario key and cost.
    mission = tmp_path / "hop.json"
    mission.write_text(json.dumps(HOP))
    options = [
        "--mission",
        str(mission),
        "--turbulence",
        "--seeding",
        "per_trial",
        "--turbulence-settings",
        json.dumps(TURBULENCE["settings"]),
        "--cost-weights",
        json.dumps(WEIGHTS),
        "--gains",
        json.dumps(best_gains),
    ]
    out = _evaluate(capsys, *options, "--seed", str(spec["seed"]), "--trial", str(best_number))
    assert out["scenario_key"] == key and out["cost"] == best_cost and out["seed"] == best_seed
    # Without the cost weights the scenario differs, and so does the cost (the check can fail).
    plain = _evaluate(capsys, *options[:-4], "--gains", json.dumps(best_gains), "--seed", str(best_seed))
    assert plain["scenario_key"] != key and plain["cost"] != best_cost
