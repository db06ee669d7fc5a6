"""Band axis and IEC 61672 A-weighting."""

from __future__ import annotations

import numpy as np
import pytest

from sim.acoustics.bands import (
    a_weighting_db,
    band_a_weighting_db,
    band_frequencies,
    band_index,
    power_sum_db,
)


def test_band_axis_is_twelfth_octave_315_to_11k3() -> None:
    f = band_frequencies()
    assert f.shape == (63,)
    np.testing.assert_allclose(f[1:] / f[:-1], 2.0 ** (1.0 / 12.0), rtol=1e-9)
    assert f[0] == pytest.approx(315.0, rel=1e-3)
    assert f[-1] == pytest.approx(11313.7, rel=1e-4)
    assert 1000.0 in set(np.round(f, 6)) or np.min(np.abs(f - 1000.0)) < 1e-6


def test_a_weighting_reference_points() -> None:
    assert a_weighting_db(1000.0) == pytest.approx(0.0, abs=0.01)
    assert band_a_weighting_db()[0] == pytest.approx(-6.6, abs=0.1)  # the 315 Hz band
    # IEC 61672-1 Table 3 at the exact base-ten frequencies (design goals, 0.1 dB resolution).
    f = 1000.0 * 10.0 ** (np.array([-12, -9, -6, -3, 3, 6, 9]) / 10.0)
    want = [-26.2, -16.1, -8.6, -3.2, 1.2, 1.0, -1.1]
    np.testing.assert_allclose(a_weighting_db(f), want, atol=0.06)


def test_band_index() -> None:
    f = band_frequencies()
    assert band_index(f[17]) == 17
    with pytest.raises(ValueError, match="freq_hz"):
        band_index(1234.0)
    with pytest.raises(ValueError, match="freq_hz"):
        a_weighting_db(-1.0)


def test_power_sum() -> None:
    assert power_sum_db(np.array([80.0, 80.0])) == pytest.approx(80.0 + 10 * np.log10(2.0))
    assert power_sum_db(np.full(4, 300.0)) == pytest.approx(300.0 + 10 * np.log10(4.0))  # no overflow
