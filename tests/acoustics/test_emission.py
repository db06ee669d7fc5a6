"""Emission models: numpy DNN, RPM law, Wunderli regression."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sim.acoustics.bands import ASSETS_DIR
from sim.acoustics.data import instant_split, load_emission_data, row_split
from sim.acoustics.emission import DnnEmission, load_dnn, rpm_law_db
from sim.acoustics.metrics import all_metrics, smape_pct
from sim.acoustics.wunderli import WunderliModel, design_matrix, fit_wunderli


def _report() -> dict:
    report = json.loads((ASSETS_DIR / "emission_training_report.json").read_text())
    return {s["split"]: s for s in report["splits"]}


@pytest.mark.parametrize("split_fn, name, file", [
    (row_split, "row", "emission_dnn_row_split.npz"),
    (instant_split, "by_instant", "emission_dnn_by_instant.npz"),
])
def test_numpy_inference_reproduces_training_metrics(split_fn, name: str, file: str) -> None:
    # The torch-trained weights evaluated by the numpy forward pass give the metrics train.py printed.
    d = load_emission_data()
    s = split_fn(d)
    m = DnnEmission.from_npz(ASSETS_DIR / file)
    got = all_metrics(d.lw_db[s.test], m.predict(d.zeta[s.test], d.rpm[s.test]))
    want = _report()[name]["dnn_test"]
    for k in want:
        assert got[k] == pytest.approx(want[k], rel=1e-4), k


def test_dnn_beats_wunderli_on_both_splits() -> None:
    # Paper Table 2 ordering: the DNN is more accurate than the regression.
    # Regression guards a little above the seeded results (row 3.5 dB, by instant 5.5 dB);
    # the paper's 2.5 dB is below what (zeta, RPM) can reach on this data (see the benchmark:
    # a table told each row's microphone and flight instant scores 3.4 dB on this split).
    limits = {"row": 3.8, "by_instant": 6.0}
    for name, r in _report().items():
        assert r["dnn_test"]["rmse_db"] < r["wunderli_test"]["rmse_db"]
        assert r["dnn_test"]["rmse_db"] < limits[name]
        assert r["dnn_test"]["smape_pct"] < r["wunderli_test"]["smape_pct"]


def test_dnn_shape_and_bad_input() -> None:
    m = load_dnn()
    out = m.predict(np.zeros(3), np.full((3, 4), 2700.0))
    assert out.shape == (3, 63) and np.all(np.isfinite(out))
    assert m.predict(0.1, np.full(4, 2700.0)).shape == (63,)
    np.testing.assert_allclose(m.predict(np.array([0.0, 0.5]), np.full(4, 2700.0)), m.predict(
        np.array([0.0, 0.5]), np.full((2, 4), 2700.0)))
    with pytest.raises(ValueError, match="rpm"):
        m.predict(0.0, np.full(3, 2700.0))
    assert m.meta["trained_on"] == "train+val"


def test_dnn_finite_over_simulator_range() -> None:
    rng = np.random.default_rng(0)
    z = rng.uniform(0.0, np.pi / 2, 2000)
    w = rng.uniform(0.0, 3000.0, (2000, 4))
    out = load_dnn().predict(z, w)
    assert np.all(np.isfinite(out)) and np.all(np.isfinite(10.0 ** (out / 10.0)))


def test_rpm_law() -> None:
    assert rpm_law_db(5000.0, 2500.0) == pytest.approx(50.0 * np.log10(2.0))  # +15.05 dB per doubling
    assert rpm_law_db(2500.0, 2500.0) == 0.0
    assert rpm_law_db(0.0, 2500.0) == rpm_law_db(10.0, 2500.0)  # floor
    with pytest.raises(ValueError, match="rpm"):
        rpm_law_db(-1.0, 2500.0)


def test_wunderli_recovers_a_known_polynomial() -> None:
    rng = np.random.default_rng(1)
    dz = rng.uniform(0, 1.6, 60)
    dw = rng.uniform(-200, 200, (60, 4))
    cp = rng.choice([0.0, -3.8], 60)
    coef = rng.normal(size=(11, 63))
    y = design_matrix(dz, dw) @ coef + cp[:, None]
    m = fit_wunderli(dz, dw, cp, y)
    np.testing.assert_allclose(m.coef, coef, atol=1e-6)
    np.testing.assert_allclose(m.predict(dz, dw, cp), y, atol=1e-8)
    with pytest.raises(ValueError, match="delta_rpm"):
        design_matrix(dz, dw[:, :3])
    assert isinstance(WunderliModel.from_npz(ASSETS_DIR / "wunderli_row_split.npz"), WunderliModel)


def test_smape_definition() -> None:
    assert smape_pct(np.array([100.0]), np.array([100.0])) == 0.0
    assert smape_pct(np.array([90.0]), np.array([110.0])) == pytest.approx(20.0)


def _random_additive(rng: np.random.Generator) -> DnnEmission:
    """A small additive model with random weights: 4 RPMs -> 8 -> 63, zeta -> 5 -> 63."""
    def layer(n_in: int, n_out: int) -> tuple[np.ndarray, np.ndarray]:
        return rng.normal(size=(n_in, n_out)), rng.normal(size=n_out)

    (w0, b0), (w1, b1) = layer(4, 8), layer(8, 63)
    (g0, c0), (g1, c1) = layer(1, 5), layer(5, 63)
    return DnnEmission(weights=(w0, w1), biases=(b0, b1), x_mean=np.full(5, 1000.0), x_std=np.full(5, 500.0),
                       y_mean=np.full(63, 60.0), y_std=np.full(63, 3.0), slope=0.01, meta={},
                       directivity_weights=(g0, g1), directivity_biases=(c0, c1))


def test_additive_structure_separates_directivity_from_rotor_speed(tmp_path) -> None:  # type: ignore[no-untyped-def]
    # L(zeta, w) = g(zeta) + h(w): the level difference between two angles is the same at any
    # rotor speeds (the Wunderli separation), and the model survives its file format exactly.
    m = _random_additive(np.random.default_rng(3))
    assert m.structure == "additive"
    w1, w2 = np.array([2600.0, 2700, 2650, 2750]), np.array([1200.0, 2900, 400, 3000])
    d1 = m.predict(0.1, w1) - m.predict(1.4, w1)
    d2 = m.predict(0.1, w2) - m.predict(1.4, w2)
    np.testing.assert_allclose(d1, d2, rtol=0, atol=1e-9)
    assert np.max(np.abs(m.predict(0.1, w1) - m.predict(0.1, w2))) > 1.0  # h does depend on RPM
    m.to_npz(tmp_path / "m.npz")
    back = DnnEmission.from_npz(tmp_path / "m.npz")
    assert back.structure == "additive"
    np.testing.assert_array_equal(back.predict(0.7, w2), m.predict(0.7, w2))


def test_shipped_structure_is_the_searched_one() -> None:
    # The model the simulator uses has the structure the row split's search chose.
    chosen = _report()["row"]["best_params"].get("structure", "joint")
    assert load_dnn().structure == chosen
    assert DnnEmission.from_npz(ASSETS_DIR / "emission_dnn_by_instant.npz").structure == (
        _report()["by_instant"]["best_params"].get("structure", "joint"))
