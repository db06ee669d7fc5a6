"""Rigid body and RK4 (sim.dynamics) against analytic truths and conservation laws."""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm

from sim._layout import (
    N_INPUT,
    N_STATE,
    N_VP,
    PITCH,
    ROLL,
    U_MX,
    U_OMEGA_DIFF,
    U_THRUST,
    VP_CAX,
    VP_CAY,
    VP_CAZ,
    VP_CDX,
    VP_CDY,
    VP_CDZ,
    VP_G,
    VP_IX,
    VP_IY,
    VP_IZ,
    VP_JR,
    VP_MASS,
    YAW,
    P,
    Q,
    R,
)
from sim.dynamics import WORK_ROWS, advance, rk4_step


def _vp(inertia=(3.8e-3, 3.8e-3, 7.1e-3), ca=(0.1, 0.1, 0.15), cd=(0.1, 0.1, 0.15), g=9.81) -> np.ndarray:
    vp = np.zeros(N_VP)
    vp[VP_MASS] = 5.2
    vp[VP_IX], vp[VP_IY], vp[VP_IZ] = inertia
    vp[VP_CAX], vp[VP_CAY], vp[VP_CAZ] = ca
    vp[VP_CDX], vp[VP_CDY], vp[VP_CDZ] = cd
    vp[VP_JR] = 6e-5
    vp[VP_G] = g
    return vp


def _integrate(x0: np.ndarray, u: np.ndarray, vp: np.ndarray, h: float, t_end: float) -> np.ndarray:
    x = x0.copy()
    work = np.zeros((WORK_ROWS, N_STATE))
    for _ in range(round(t_end / h)):
        rk4_step(x, u, vp, h, work)
    return x


def _rotation(roll: float, pitch: float, yaw: float) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return rz @ ry @ rx


def test_rk4_converges_at_fourth_order() -> None:
    """Halving h divides the error by ~16 on a smooth, fully coupled trajectory."""
    vp = _vp()
    x0 = np.zeros(N_STATE)
    x0[3:6] = (2.0, -1.0, 0.5)
    x0[ROLL], x0[PITCH], x0[YAW] = 0.2, -0.1, 0.3
    x0[P], x0[Q], x0[R] = 1.0, -0.5, 0.3
    u = np.zeros(N_INPUT)
    u[U_THRUST] = 55.0
    u[U_MX] = 0.01
    u[U_OMEGA_DIFF] = 30.0
    ref = _integrate(x0, u, vp, 0.5e-4, 0.4)
    errors = [np.max(np.abs(_integrate(x0, u, vp, h, 0.4) - ref)) for h in (0.008, 0.004, 0.002)]
    orders = [math.log2(errors[i] / errors[i + 1]) for i in range(2)]
    assert all(3.7 < p < 4.3 for p in orders), (errors, orders)


def test_torque_free_rotation_conserves_energy_and_angular_momentum() -> None:
    """C_a = 0, no moments, no gyro: E = 1/2 w.I.w and |I w| are invariants (Euler's equations)."""
    inertia = np.array([3.8e-3, 5.0e-3, 7.1e-3])  # asymmetric, so the rates really exchange
    vp = _vp(inertia=tuple(inertia), ca=(0.0, 0.0, 0.0))
    x = np.zeros(N_STATE)
    x[P], x[Q], x[R] = 3.0, 1.0, -2.0
    w0 = x[P:R + 1].copy()
    e0 = 0.5 * np.sum(inertia * w0**2)
    l0 = np.linalg.norm(inertia * w0)
    x1 = _integrate(x, np.zeros(N_INPUT), vp, 0.002, 5.0)
    w1 = x1[P:R + 1]
    assert not np.allclose(w1, w0, atol=1e-3)  # the body really tumbles
    assert abs(0.5 * np.sum(inertia * w1**2) / e0 - 1.0) < 1e-8
    assert abs(np.linalg.norm(inertia * w1) / l0 - 1.0) < 1e-8


def test_euler_kinematics_match_the_rotation_matrix() -> None:
    """Constant body rates (spherical inertia, no torque): R(t) = R(0) expm(t [w]x)."""
    vp = _vp(inertia=(4e-3, 4e-3, 4e-3), ca=(0.0, 0.0, 0.0))
    x = np.zeros(N_STATE)
    x[ROLL], x[PITCH], x[YAW] = 0.3, -0.2, 0.5
    w = np.array([0.7, 0.4, -0.6])
    x[P:R + 1] = w
    t = 1.5
    x1 = _integrate(x, np.zeros(N_INPUT), vp, 0.001, t)
    skew = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    expected = _rotation(0.3, -0.2, 0.5) @ expm(t * skew)
    assert np.max(np.abs(_rotation(x1[ROLL], x1[PITCH], x1[YAW]) - expected)) < 1e-9


def test_hover_thrust_balances_gravity_and_drag_uses_air_velocity() -> None:
    """Level hover with T = m g stays put; a wind gives the drag force C_d (w - v) on a still body."""
    vp = _vp()
    u = np.zeros(N_INPUT)
    u[U_THRUST] = 5.2 * 9.81
    x = np.zeros(N_STATE)
    x[2] = 10.0
    x1 = _integrate(x, u, vp, 0.002, 1.0)
    assert np.max(np.abs(x1 - x)) < 1e-12
    from sim.dynamics import rhs

    u[5:8] = (3.0, -2.0, 1.0)
    dx = np.zeros(N_STATE)
    rhs(x, u, vp, dx)
    np.testing.assert_allclose(dx[3:6], np.array([0.1 * 3.0, 0.1 * -2.0, 0.15 * 1.0]) / 5.2, rtol=1e-12)


def test_ground_contact_clamps_altitude_and_sink_rate() -> None:
    vp = _vp()
    x = np.zeros(N_STATE)
    work = np.zeros((WORK_ROWS, N_STATE))
    for _ in range(100):
        advance(x, np.zeros(N_INPUT), vp, 0.008, 4, work)
    assert x[2] == 0.0 and x[5] == 0.0


def test_single_step_rk4_at_8ms_is_unstable_at_high_body_rate() -> None:
    """Why the rigid body is sub-stepped (physics.md): with the quadratic damping C_a p|p| and
    I_x = 3.8e-3, one RK4 step of 8 ms is unstable above ~6.6 rad/s; a saturated roll moment
    drives ~11 rad/s. Four 2 ms substeps settle on the true equilibrium p* = sqrt(M / C_a)."""
    vp = _vp()
    moment = 0.32 * 38.0  # arm x T_max
    u = np.zeros(N_INPUT)
    u[U_MX] = moment
    p_star = math.sqrt(moment / 0.1)
    work = np.zeros((WORK_ROWS, N_STATE))
    runs = {}
    for substeps in (1, 4):
        x = np.zeros(N_STATE)
        x[P] = p_star * 0.9
        history = []
        for _ in range(50):
            advance(x, u, vp, 0.008, substeps, work)
            x[ROLL] = x[PITCH] = x[YAW] = 0.0  # isolate the rate equation
            history.append(x[P])
        runs[substeps] = np.array(history)
    assert abs(runs[4][-1] / p_star - 1.0) < 1e-6
    single = runs[1]
    assert not np.all(np.isfinite(single)) or np.max(np.abs(single - p_star)) > 10 * p_star
