"""In-loop SWL table: shape, physics invariants, consistency with the DNN."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.acoustics.bands import power_sum_db
from sim.acoustics.data import load_emission_data
from sim.acoustics.emission import RPM_FLOOR, load_dnn
from sim.acoustics.inloop import default_swl_table, source_swl_step, swl_bilinear


def test_grids_uniform_and_finite() -> None:
    t = default_swl_table()
    assert t.zeta[0] == 0.0 and t.zeta[-1] == pytest.approx(math.pi)
    assert t.rpm[0] == 0.0 and t.rpm[-1] == 3000.0
    np.testing.assert_allclose(np.diff(t.zeta), t.zeta_step)
    np.testing.assert_allclose(np.diff(t.rpm), t.rpm_step)
    assert t.level_db.shape == (t.zeta.size, t.rpm.size)
    assert np.all(np.isfinite(t.level_db))
    power = 10.0 ** (t.level_db / 10.0)
    assert np.all(np.isfinite(power)) and np.all(power > 0.0)
    band = t.band_table.level_db
    assert band.shape[-1] == 63 and np.all(np.isfinite(band)) and np.all(10.0 ** (band / 10.0) > 0.0)
    assert default_swl_table() is t  # cached


def test_louder_below_than_sideways_and_grows_with_rpm() -> None:
    t = default_swl_table()
    i_side = round((math.pi / 2) / t.zeta_step)
    assert np.all(t.level_db[0] > t.level_db[i_side] + 10.0)  # the data: about 20 dB
    above = t.rpm >= RPM_FLOOR
    assert np.all(np.diff(t.level_db[:, above], axis=1) > 0.0)
    assert np.all(np.diff(t.level_db, axis=1) >= 0.0)


def test_table_is_anchored_at_the_real_reference() -> None:
    # At the data's hover reference (mean 2719.5 RPM) one rotor is the DNN's whole-drone level
    # minus 10 log10(4): the table is not the 2720 RPM spectrum relabelled as 2500 RPM.
    t = default_swl_table()
    ref = load_emission_data().reference_rpm
    whole = power_sum_db(load_dnn().predict(t.zeta[:91], np.broadcast_to(ref, (91, 4))), axis=-1)
    per_rotor = t.lookup_db(t.zeta[:91], np.full(91, t.anchor_rpm))
    np.testing.assert_allclose(per_rotor, whole - 10.0 * np.log10(4.0), atol=0.02)
    at_2500 = t.lookup_db(0.0, 2500.0)
    assert at_2500 == pytest.approx(per_rotor[0] + 50.0 * np.log10(2500.0 / t.anchor_rpm), abs=0.02)


def test_mirror_about_rotor_plane() -> None:
    t = default_swl_table()
    np.testing.assert_allclose(t.level_db, t.level_db[::-1], atol=1e-9)


def test_four_equal_rotors_add_6_02_db() -> None:
    t = default_swl_table()
    one = t.lookup_db(0.2, 2400.0)
    four = t.source_swl_db(0.2, np.full(4, 2400.0))
    assert four - one == pytest.approx(10.0 * np.log10(4.0), abs=1e-9)
    assert four - one == pytest.approx(6.02, abs=0.005)


def test_numba_kernels_match_numpy() -> None:
    t = default_swl_table()
    rng = np.random.default_rng(2)
    for _ in range(20):
        z, w = rng.uniform(0, math.pi), rng.uniform(0, 3000, 4)
        assert swl_bilinear(t.level_db, t.zeta_step, t.rpm_step, z, w[0]) == pytest.approx(
            float(t.lookup_db(z, w[0])), abs=1e-12)
        assert source_swl_step(t.level_db, t.zeta_step, t.rpm_step, z, w) == pytest.approx(
            float(t.source_swl_db(z, w)), abs=1e-9)
        # The separable form: one rotor at the reference speed in zeta, plus the RPM law.
        sep = t.zeta_level_db[0] + 10 * np.log10(np.sum((np.maximum(w, t.rpm_floor) / t.reference_rpm) ** 5))
        assert source_swl_step(t.level_db, t.zeta_step, t.rpm_step, 0.0, w) == pytest.approx(sep, abs=0.01)
    # Bilinear on the grid nodes is exact.
    assert swl_bilinear(t.level_db, t.zeta_step, t.rpm_step, t.zeta[7], t.rpm[100]) == pytest.approx(
        t.level_db[7, 100])


def test_bad_inputs() -> None:
    t = default_swl_table()
    with pytest.raises(ValueError, match="rpm"):
        t.source_swl_db(0.0, np.ones(3))
    with pytest.raises(ValueError, match="finite"):
        t.lookup_db(float("nan"), 100.0)
