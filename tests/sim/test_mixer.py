"""Mixer (sim.mixer): allocation followed by the rotor table returns the command; saturation is sane."""

from __future__ import annotations

import numpy as np
import pytest

from sim.engine import _rotor_arrays, hover_point
from sim.interp import bilinear
from sim.mixer import invert_thrust, mix

ARM = 0.32
RPM_MAX = 3000.0


@pytest.fixture(scope="module")
def table(rotor_model: str):
    return _rotor_arrays(rotor_model)


def _forces(table, rpm: np.ndarray, v_inf: float) -> tuple[np.ndarray, np.ndarray]:
    t_tab, q_tab, rs, vs = table
    t = np.array([bilinear(t_tab, r, rs, v_inf, vs) for r in rpm])
    q = np.array([bilinear(q_tab, r, rs, v_inf, vs) for r in rpm])
    return t, q


def _produced(table, rpm: np.ndarray, v_inf: float) -> np.ndarray:
    t, q = _forces(table, rpm, v_inf)
    return np.array([t.sum(), ARM * (t[3] - t[1]), ARM * (t[2] - t[0]), q[0] - q[1] + q[2] - q[3]])


def test_thrust_inversion_is_exact(table) -> None:
    t_tab, _, rs, vs = table
    rng = np.random.default_rng(1)
    for _ in range(200):
        v = rng.uniform(0.0, 6.0)
        t_max = bilinear(t_tab, RPM_MAX, rs, v, vs)
        target = rng.uniform(0.05, 0.95) * t_max
        rpm = invert_thrust(t_tab, rs, vs, v, target, RPM_MAX)
        assert 0.0 < rpm < RPM_MAX
        assert abs(bilinear(t_tab, rpm, rs, v, vs) / target - 1.0) < 1e-9


def test_unsaturated_allocation_returns_the_command(table) -> None:
    """u1..u3 exact (1e-9 relative); u4 within the error of the hover Q/T fit (physics.md, Mixer)."""
    t_tab, q_tab, rs, vs = table
    _, kappa = hover_point(t_tab, q_tab, rs, vs, 5.2 * 9.81, RPM_MAX)
    rng = np.random.default_rng(2)
    rpm = np.zeros(4)
    for _ in range(200):
        v = rng.uniform(0.0, 3.0)
        u = np.array([rng.uniform(40.0, 70.0), rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5),
                      rng.uniform(-0.05, 0.05)])
        mix(u[0], u[1], u[2], u[3], ARM, kappa, t_tab, rs, vs, v, RPM_MAX, rpm)
        got = _produced(table, rpm, v)
        np.testing.assert_allclose(got[:3], u[:3], rtol=1e-9, atol=1e-9 * u[0])
        # yaw: the rotors give sum(+-Q(T_i)) where the allocation assumed Q = kappa T
        t, q = _forces(table, rpm, v)
        fit_error = np.sum(np.abs(q - kappa * t))
        assert abs(got[3] - u[3]) <= fit_error + 1e-12


def test_hover_command_gives_four_equal_hover_rpms(table) -> None:
    t_tab, q_tab, rs, vs = table
    rpm_h, kappa = hover_point(t_tab, q_tab, rs, vs, 5.2 * 9.81, RPM_MAX)
    rpm = np.zeros(4)
    mix(5.2 * 9.81, 0.0, 0.0, 0.0, ARM, kappa, t_tab, rs, vs, 0.0, RPM_MAX, rpm)
    np.testing.assert_allclose(rpm, rpm_h, rtol=1e-12)
    assert 1500.0 < rpm_h < 1900.0  # ~1689 RPM with the surrogate, ~1730 with BEMT (physics.md)
    assert abs(_produced(table, rpm, 0.0)[3]) < 1e-12  # no yaw moment at hover


@pytest.mark.parametrize("u", [
    (1e4, 0.0, 0.0, 0.0),  # far beyond max thrust
    (-50.0, 0.0, 0.0, 0.0),  # negative thrust
    (160.0, 5.0, 0.0, 0.0),  # full thrust plus a roll moment
    (20.0, 0.0, -50.0, 0.0),  # pitch moment beyond what the rotors can give
    (50.0, 0.0, 0.0, 5.0),  # huge yaw demand
    (50.0, 3.0, -2.0, 1.0),
])
def test_saturation_is_sane(table, u) -> None:
    """Rotor speeds stay in [0, max]; roll/pitch moments keep their sign (they come before the
    collective), and the yaw share gives way first."""
    t_tab, q_tab, rs, vs = table
    _, kappa = hover_point(t_tab, q_tab, rs, vs, 5.2 * 9.81, RPM_MAX)
    rpm = np.zeros(4)
    mix(*u, ARM, kappa, t_tab, rs, vs, 0.0, RPM_MAX, rpm)
    assert np.all(np.isfinite(rpm)) and np.all(rpm >= 0.0) and np.all(rpm <= RPM_MAX)
    got = _produced(table, rpm, 0.0)
    for k in (1, 2):
        if u[k] != 0.0:
            assert np.sign(got[k]) == np.sign(u[k])
            assert abs(got[k]) > 0.5 * min(abs(u[k]), ARM * bilinear(t_tab, RPM_MAX, rs, 0.0, vs))
        else:
            assert abs(got[k]) < 1e-9
    if u[0] >= 1e4:
        np.testing.assert_allclose(rpm, RPM_MAX)
    if u[0] < 0:
        np.testing.assert_allclose(rpm, 0.0)
    if u[3] > 0 and u[1] == u[2] == 0:
        assert got[3] > 0 and abs(got[0] - u[0]) < 1e-6 * u[0]  # thrust kept, yaw reduced
