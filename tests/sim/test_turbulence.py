"""Dryden turbulence (sim.turbulence) against MIL-F-8785C: variances and PSDs (paper B.1-B.3)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.signal import welch

from sim.turbulence import KNOT_M_S, dryden_psd, dryden_scales, dryden_series

DT = 0.008
ALT_M = 50.0
SPEED = 20.0
W20_KT = 15.0


@pytest.fixture(scope="module")
def series() -> np.ndarray:
    # 16,000 s: about 400 correlation times of the slowest (u) component
    return dryden_series(2_000_000, DT, ALT_M, SPEED, W20_KT, seed=7)


def test_scales_follow_the_low_altitude_formulas() -> None:
    h_ft = ALT_M / 0.3048
    su, sw, lu, lw = dryden_scales(ALT_M, W20_KT * KNOT_M_S, 10.0)
    assert sw == pytest.approx(0.1 * W20_KT * KNOT_M_S)
    assert su == pytest.approx(sw / (0.177 + 0.000823 * h_ft) ** 0.4)
    assert lu == pytest.approx(h_ft / (0.177 + 0.000823 * h_ft) ** 1.2 * 0.3048)
    assert lw == pytest.approx(ALT_M)
    # altitude floor at 10 ft
    assert dryden_scales(0.0, 7.7, 10.0)[3] == pytest.approx(10 * 0.3048)


def test_sample_variance_matches_sigma_squared(series: np.ndarray) -> None:
    su, sw, _, _ = dryden_scales(ALT_M, W20_KT * KNOT_M_S, 10.0)
    var = series.var(axis=0)
    np.testing.assert_allclose(var, [su**2, su**2, sw**2], rtol=0.10)


def test_psd_matches_b1_b3_over_a_decade(series: np.ndarray) -> None:
    """Welch PSD within 1.5 dB of the standard Dryden forms over a decade around each corner.

    (Standard forms, see the note in sim.turbulence: the paper's printed B.2/B.3 do not
    integrate to sigma^2.)
    """
    _, _, lu, lw = dryden_scales(ALT_M, W20_KT * KNOT_M_S, 10.0)
    f, pxx = welch(series, fs=1.0 / DT, nperseg=2**16, axis=0)
    theory = dryden_psd(f, ALT_M, SPEED, W20_KT)
    for comp, scale in ((0, lu), (1, lu), (2, lw)):
        f_c = SPEED / (2 * np.pi * scale)
        edges = np.geomspace(0.5 * f_c, 5.0 * f_c, 4)  # one decade, in 1/3-decade bins
        for lo, hi in itertools.pairwise(edges):
            sel = (f >= lo) & (f < hi)
            assert sel.sum() >= 2
            ratio_db = 10 * np.log10(pxx[sel, comp].mean() / theory[sel, comp].mean())
            assert abs(ratio_db) < 1.5, (comp, lo, hi, ratio_db)


def test_same_seed_same_gusts_other_seed_other_gusts() -> None:
    a = dryden_series(1000, DT, 30.0, 5.0, seed=3)
    b = dryden_series(1000, DT, 30.0, 5.0, seed=3)
    c = dryden_series(1000, DT, 30.0, 5.0, seed=4)
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)
