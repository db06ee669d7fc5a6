"""The DNN surrogate against the BEMT, its range checks, and the torch-free import."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from sim.rotor.metrics import smape
from sim.rotor.surrogate import SURROGATE_FILE


def test_agrees_with_bemt_on_fresh_random_points(bemt, surrogate) -> None:
    # Points the training never saw (other seed); the bound is 2 % SMAPE.
    rng = np.random.default_rng(987_654)
    rpm, v = rng.uniform(0, 4000, 400), rng.uniform(0, 20, 400)
    rpm[:40], v[40:80] = 0.0, 0.0
    tb, qb, pb = bemt.forces(rpm, v)
    ts, qs, ps = surrogate.forces(rpm, v)
    for truth, pred in ((tb, ts), (qb, qs), (pb, ps)):
        assert smape(truth, pred) <= 2.0


def test_agrees_with_bemt_in_the_flight_envelope(bemt, surrogate) -> None:
    rng = np.random.default_rng(5)
    rpm, v = rng.uniform(1000, 3000, 200), rng.uniform(0, 5, 200)
    tb, qb, _ = bemt.forces(rpm, v)
    ts, qs, _ = surrogate.forces(rpm, v)
    assert np.max(np.abs(ts / tb - 1)) < 0.02
    assert np.max(np.abs(qs / qb - 1)) < 0.02


def test_held_out_metrics_stored_with_the_weights(surrogate) -> None:
    val = surrogate.metadata["validation"]["smape_pct"]
    assert all(val[k] <= 2.0 for k in ("T", "Q", "P", "overall"))
    assert surrogate.metadata["n_samples"] >= 8000


def test_weights_file_is_small() -> None:
    assert SURROGATE_FILE.stat().st_size < 2_000_000


@pytest.mark.parametrize(("rpm", "v", "word"), [(4100.0, 0.0, "rpm"), (1000.0, 21.0, "v_inf")])
def test_outside_trained_range_raises(surrogate, rpm: float, v: float, word: str) -> None:
    with pytest.raises(ValueError, match=word):
        surrogate.forces(rpm, v)


def test_six_outputs_consistent(surrogate) -> None:
    out = surrogate.evaluate(np.array([1500.0, 2500.0]), np.array([0.0, 3.0]))
    n = np.array([1500.0, 2500.0]) / 60
    np.testing.assert_allclose(out["CT"], out["T"] / (1.225 * n**2 * 0.6**4), rtol=1e-12)
    np.testing.assert_allclose(out["CP"], 2 * np.pi * out["CQ"], rtol=1e-12)


def test_import_sim_rotor_does_not_import_torch() -> None:
    code = (
        "import sys, numpy as np; import sim.rotor as r; m = r.SurrogateRotor(); m.forces(2000.0, 1.0); "
        "r.default_rotor_table(); assert 'torch' not in sys.modules, 'torch imported'"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
