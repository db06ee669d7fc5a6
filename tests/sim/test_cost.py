"""Cost (sim.cost): the shipped weights are what a fresh calibration gives, and they put the
manual baseline's terms at the paper's magnitudes (physics.md, Cost)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sim.cost import CALIBRATION_TARGETS, TERM_NAMES, WEIGHTS_FILE, calibrate, combine
from sim.engine import evaluate
from sim.gains import named_gains
from sim.params import CostWeights, Scenario


@pytest.fixture(scope="module")
def shipped() -> dict:
    return json.loads(WEIGHTS_FILE.read_text())


def test_shipped_weights_match_a_fresh_calibration(shipped: dict) -> None:
    fresh = calibrate(rotor_model=shipped["rotor_model"])
    for name in TERM_NAMES:
        assert fresh["weights"][name] == pytest.approx(shipped["weights"][name], rel=1e-9), name


def test_default_weights_are_the_shipped_ones(shipped: dict) -> None:
    w = CostWeights()
    for name in TERM_NAMES:
        assert getattr(w, name) == shipped["weights"][name]


def test_baseline_terms_take_the_paper_magnitudes(shipped: dict) -> None:
    sc = Scenario.default("training_composite").replace(rotor_model=shipped["rotor_model"])
    ev = evaluate(named_gains("manual")[None], sc, [0])[0]
    for name, target in CALIBRATION_TARGETS.items():
        assert ev.terms[name] == pytest.approx(target, rel=1e-9)
    assert 75.0 < ev.terms["mission_time"] < 90.0  # w_t = 1: the paper's ~80 s
    assert 205.0 < ev.cost < 235.0  # paper: 218.2


def test_combine_weights_each_term_and_sums() -> None:
    raw = np.arange(1.0, 10.0)
    cost, terms, raw_d = combine(raw, CostWeights())
    assert list(terms) == list(TERM_NAMES) == list(raw_d)
    assert cost == pytest.approx(sum(terms.values()))
    assert terms["mission_time"] == pytest.approx(raw[0] * CostWeights().mission_time)
