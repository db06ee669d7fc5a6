"""Cost (sim.cost): Eq. 17 weights each raw term and sums them; the default weights are the shipped ones."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hushtune.names import TERM_NAMES
from sim.calibration import WEIGHTS_FILE
from sim.cost import NONFINITE_PENALTY, combine
from sim.params import CostWeights


def test_default_weights_are_the_shipped_ones() -> None:
    shipped = json.loads(WEIGHTS_FILE.read_text())["weights"]
    w = CostWeights()
    for name in TERM_NAMES:
        assert getattr(w, name) == shipped[name]


def test_combine_weights_each_term_and_sums() -> None:
    raw = np.arange(1.0, 10.0)
    cost, terms, raw_d = combine(raw, CostWeights())
    assert list(terms) == list(TERM_NAMES) == list(raw_d)
    assert cost == pytest.approx(sum(terms.values()))
    assert terms["mission_time"] == pytest.approx(raw[0] * CostWeights().mission_time)


def test_a_non_finite_contribution_becomes_the_finite_penalty() -> None:
    raw = np.ones(len(TERM_NAMES))
    raw[TERM_NAMES.index("noise")] = np.inf
    cost, terms, _ = combine(raw, CostWeights())
    assert terms["noise"] == NONFINITE_PENALTY and np.isfinite(cost)
