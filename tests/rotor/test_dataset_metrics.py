"""Data set determinism and split; the SMAPE definition; the report."""

from __future__ import annotations

import numpy as np
import pytest

from sim.rotor.dataset import make_dataset
from sim.rotor.metrics import error_report, mae, rmse, smape
from sim.rotor.report import rotor_report


def test_dataset_is_seeded_and_split_80_20(bemt) -> None:
    a = make_dataset(500, seed=3, model=bemt)
    b = make_dataset(500, seed=3, model=bemt)
    np.testing.assert_array_equal(a.rpm, b.rpm)
    np.testing.assert_array_equal(a.outputs["T"], b.outputs["T"])
    assert len(a.train_idx) == 400 and len(a.val_idx) == 100
    assert not set(a.train_idx) & set(a.val_idx)
    assert np.sum(a.v_inf == 0) == 25  # the hover line
    assert a.rpm.min() >= 0 and a.rpm.max() <= 4000 and a.v_inf.max() <= 20
    assert not np.array_equal(make_dataset(500, seed=4, model=bemt).rpm, a.rpm)


def test_smape_definition() -> None:
    assert smape(np.array([1.0, 0.0]), np.array([1.0, 0.0])) == 0.0  # both-zero term skipped
    assert smape(np.array([1.0]), np.array([3.0])) == pytest.approx(100.0)  # 2*2/(1+3)
    assert smape(np.array([0.0, 2.0]), np.array([1.0, 2.0])) == pytest.approx(100.0)  # (200 + 0) / 2
    assert np.isnan(smape(np.zeros(3), np.zeros(3)))
    assert rmse(np.zeros(2), np.array([3.0, 4.0])) == pytest.approx(np.sqrt(12.5))
    assert mae(np.zeros(2), np.array([3.0, -4.0])) == pytest.approx(3.5)
    rep = error_report({"T": np.ones(2), "Q": np.ones(2), "P": np.ones(2)},
                       {"T": np.ones(2), "Q": np.full(2, 3.0), "P": np.ones(2)})
    assert rep["smape_pct"]["Q"] == pytest.approx(100.0)
    assert rep["smape_pct"]["overall"] == pytest.approx(100.0 / 3)
    with pytest.raises(ValueError, match="shape"):
        smape(np.zeros(2), np.zeros(3))


def test_rotor_report() -> None:
    rep = rotor_report(n_check=50)
    assert rep["hover_rpm"]["surrogate"] == pytest.approx(rep["hover_rpm"]["bemt"], rel=0.01)
    assert [row["rpm"] for row in rep["hover"]] == [1000.0, 2000.0, 2500.0, 3000.0]
    assert all(row["T_n_bemt"] > 0 and row["P_w_bemt"] > 0 for row in rep["hover"])
    assert all(v <= 2.0 for v in rep["surrogate"]["fresh_points_smape_pct"].values())
