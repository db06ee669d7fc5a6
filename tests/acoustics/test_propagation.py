"""Propagation (Eq. 15-16) and the directivity decomposition (Eq. D.6-D.7)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.acoustics.absorption import absorption_db_per_m
from sim.acoustics.bands import band_frequencies
from sim.acoustics.propagation import (
    band_spl_db,
    body_down_axis,
    broadband_db,
    directivity_index_db,
    radiation_angle,
    spreading_db,
)


def test_spreading_doubling_distance_is_minus_6_02_db() -> None:
    lw = np.full(63, 90.0)
    near = band_spl_db(lw, 5.0, np.zeros(63))
    far = band_spl_db(lw, 10.0, np.zeros(63))
    np.testing.assert_allclose(far - near, -20.0 * np.log10(2.0), atol=1e-12)
    assert broadband_db(far) - broadband_db(near) == pytest.approx(-6.02, abs=0.001)
    assert spreading_db(1.0) == pytest.approx(10.0 * np.log10(4.0 * math.pi))


def test_absorption_enters_per_band_times_distance() -> None:
    alpha = absorption_db_per_m(band_frequencies(), 15.0, 60.0, 101.325)
    lw = np.full(63, 90.0)
    diff = band_spl_db(lw, 100.0, alpha) - band_spl_db(lw, 100.0, np.zeros(63))
    np.testing.assert_allclose(diff, -100.0 * alpha)
    assert diff[-1] < diff[0] < 0.0  # high bands lose more


def test_a_weighting_lowers_a_flat_spectrum() -> None:
    lp = np.full(63, 60.0)
    assert broadband_db(lp, a_weighted=True) < broadband_db(lp)


def test_directivity_decomposition() -> None:
    zeta = np.linspace(0.0, math.pi, 181)
    iso = np.full((181, 63), 80.0)
    l_mean, di = directivity_index_db(iso, zeta)
    np.testing.assert_allclose(l_mean, 80.0, atol=1e-3)  # isotropic source: DI = 0
    np.testing.assert_allclose(di, 0.0, atol=1e-3)
    lev = 80.0 + 10.0 * np.log10(np.cos(zeta) ** 2 + 1e-3)[:, None] * np.ones(63)
    l_mean, di = directivity_index_db(lev, zeta)
    np.testing.assert_allclose(l_mean[None, :] + di, lev, atol=1e-9)
    # A dipole (cos^2) averages to 1/3 of its on-axis intensity: DI on axis = +4.77 dB.
    assert di[0, 0] == pytest.approx(10.0 * np.log10(3.0), abs=0.02)


def test_radiation_angle_follows_the_body_axis() -> None:
    down = body_down_axis(np.array([[0.0, 0.0, 0.0], [0.3, 0.0, 0.0]]))
    np.testing.assert_allclose(down[0], [0.0, 0.0, -1.0], atol=1e-12)
    src = np.array([0.0, 0.0, 10.0])
    rec = np.array([0.0, 0.0, 0.0])
    assert radiation_angle(down[0], src, rec) == pytest.approx(0.0, abs=1e-7)
    assert radiation_angle(down[1], src, rec) == pytest.approx(0.3, abs=1e-9)
    # Grazing receivers reach nearly 90 deg (the companion code never exceeded 45 deg).
    side = radiation_angle(down[0], np.array([0.0, 0.0, 1.0]), np.array([14.0, 0.0, 0.0]))
    assert side == pytest.approx(math.atan2(14.0, 1.0), abs=1e-12)
    assert math.degrees(side) > 85.0


def test_bad_inputs() -> None:
    with pytest.raises(ValueError, match="distance"):
        spreading_db(-1.0)
    with pytest.raises(ValueError, match="distance"):
        band_spl_db(np.zeros(63), np.array([1.0, -2.0]), np.zeros(63))
    with pytest.raises(ValueError, match="63"):
        band_spl_db(np.zeros(62), 1.0, np.zeros(63))
    with pytest.raises(ValueError, match="zero distance"):
        radiation_angle(np.array([0, 0, -1.0]), np.zeros(3), np.zeros(3))
