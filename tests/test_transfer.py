"""services/transfer.py: the panel flown under both presets; Spearman and regrets by their definitions."""

from __future__ import annotations

import numpy as np
import pytest

from services.transfer import BEST_PAPER, BEST_REALISTIC, Conditions, mean_costs, report, spearman
from sim.engine import evaluate
from sim.gains import named_gains, realistic_reference


def test_spearman_is_the_rank_formula() -> None:
    """Distinct values: rho = 1 - 6 sum d^2 / (n (n^2 - 1))."""
    a = [3.0, 1.0, 4.0, 1.5, 9.0, 2.6]
    b = [10.0, 30.0, 20.0, 50.0, 40.0, 60.0]
    ra, rb = np.argsort(np.argsort(a)), np.argsort(np.argsort(b))
    n = len(a)
    assert spearman(a, b) == pytest.approx(1 - 6 * np.sum((ra - rb) ** 2) / (n * (n * n - 1)))
    assert spearman(a, a) == pytest.approx(1.0)


def test_report_costs_are_the_mean_evaluations_and_regrets_their_differences() -> None:
    cond = Conditions(missions=("unseen_test",), seeds=(0, 1))
    panel = {BEST_PAPER: named_gains("manual-damped"), BEST_REALISTIC: realistic_reference()}
    out = report(panel, cond)
    from services.transfer import scenario

    for name, gains in panel.items():
        for preset in ("paper", "realistic"):
            sc = scenario(preset, "unseen_test", cond)
            direct = np.mean([e.cost for e in evaluate(np.stack([gains, gains]), sc, [0, 1])])
            assert out["panel"][name][f"cost_{preset}"] == pytest.approx(direct, rel=1e-12)
    real = out["panel"]
    assert out["regret_paper_to_realistic"] == pytest.approx(
        real[BEST_PAPER]["cost_realistic"] - real[BEST_REALISTIC]["cost_realistic"])
    assert out["regret_paper_to_realistic"] > 1000  # manual-damped diverges under the realistic preset
    assert out["regret_realistic_to_paper"] == pytest.approx(
        real[BEST_REALISTIC]["cost_paper"] - real[BEST_PAPER]["cost_paper"])
    assert mean_costs(realistic_reference(), "realistic", cond).shape == (1,)
