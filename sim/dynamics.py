"""Rigid-body dynamics of the quadrotor and its RK4 integrator (paper Eq. 1-11, Appendix C).

State ``x[12]`` (layout in ``sim._layout``): world position [m], world velocity
[m/s], Euler angles roll, pitch, yaw [rad] (body-to-world R = Rz(yaw) Ry(pitch)
Rx(roll)), body rates p, q, r [rad/s]. Inputs ``u[8]`` are held over a control
step: total thrust [N], body moments [N m], the signed rotor-speed sum
Omega_diff [rad/s] of the gyroscopic term, and the wind [m/s].

Notes:
    physics.md, Frames: drag acts on the air-relative velocity, Euler-angle rates
    follow from body rates through the kinematic matrix (not p = roll rate), and the
    rigid body is sub-stepped (4 x 2 ms per 8 ms control step) because single-step
    RK4 at 8 ms is unstable above about 6.6 rad/s with the quadratic damping C_a.
"""

from __future__ import annotations

import math

import numpy as np

from sim._jit import njit
from sim._layout import (
    N_STATE,
    PITCH,
    ROLL,
    U_MX,
    U_MY,
    U_MZ,
    U_OMEGA_DIFF,
    U_THRUST,
    U_WX,
    U_WY,
    U_WZ,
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
    VX,
    VY,
    VZ,
    YAW,
    P,
    Q,
    R,
    X,
    Y,
    Z,
)
from sim.interp import wrap_angle

#: Rows of the RK4 scratch array ``work[WORK_ROWS, 12]``: k1..k4, stage state, stage trig, trig.
WORK_ROWS = 7


@njit(inline="always")
def kinematics(x: np.ndarray, sphi: float, cphi: float, sth: float, dx: np.ndarray, inv_cth: float) -> None:
    """Position and Euler-angle rates into ``dx``: r' = v, (roll, pitch, yaw)' = W(roll, pitch) omega."""
    dx[X] = x[VX]
    dx[Y] = x[VY]
    dx[Z] = x[VZ]
    q = x[Q]
    r = x[R]
    sq_cr = sphi * q + cphi * r
    dx[ROLL] = x[P] + sq_cr * sth * inv_cth
    dx[PITCH] = cphi * q - sphi * r
    dx[YAW] = sq_cr * inv_cth


@njit
def rhs_trig(x: np.ndarray, sphi: float, cphi: float, sth: float, cth: float, spsi: float, cpsi: float,
             u: np.ndarray, vp: np.ndarray, dx: np.ndarray) -> None:
    """Time derivative of the state into ``dx[12]`` (Eq. 1-4, 9-11), given sin/cos of the Euler angles."""
    p = x[P]
    q = x[Q]
    r = x[R]
    inv_m = 1.0 / vp[VP_MASS]
    thrust = u[U_THRUST]
    # third column of R: the body z axis in the world frame (Eq. 2-4)
    bzx = cpsi * sth * cphi + spsi * sphi
    bzy = spsi * sth * cphi - cpsi * sphi
    bzz = cth * cphi
    kinematics(x, sphi, cphi, sth, dx, 1.0 / cth)
    dx[VX] = (thrust * bzx - vp[VP_CDX] * (x[VX] - u[U_WX])) * inv_m
    dx[VY] = (thrust * bzy - vp[VP_CDY] * (x[VY] - u[U_WY])) * inv_m
    dx[VZ] = (thrust * bzz - vp[VP_CDZ] * (x[VZ] - u[U_WZ])) * inv_m - vp[VP_G]
    ix = vp[VP_IX]
    iy = vp[VP_IY]
    iz = vp[VP_IZ]
    jw = vp[VP_JR] * u[U_OMEGA_DIFF]
    dx[P] = (u[U_MX] - vp[VP_CAX] * abs(p) * p - jw * q - (iz - iy) * q * r) * (1.0 / ix)
    dx[Q] = (u[U_MY] - vp[VP_CAY] * abs(q) * q + jw * p - (ix - iz) * p * r) * (1.0 / iy)
    dx[R] = (u[U_MZ] - vp[VP_CAZ] * abs(r) * r - (iy - ix) * p * q) * (1.0 / iz)


@njit
def rhs(x: np.ndarray, u: np.ndarray, vp: np.ndarray, dx: np.ndarray) -> None:
    """Time derivative of the state, written into ``dx[12]`` (Eq. 1-4, 9-11)."""
    rhs_trig(x, math.sin(x[ROLL]), math.cos(x[ROLL]), math.sin(x[PITCH]), math.cos(x[PITCH]),
             math.sin(x[YAW]), math.cos(x[YAW]), u, vp, dx)


@njit
def _shift(trig: np.ndarray, i: int, a0: float, a1: float, out: np.ndarray) -> None:
    """sin/cos of ``a1`` from those of a nearby ``a0`` (``trig[2i], trig[2i+1]``) into ``out[2i:2i+2]``.

    Angle addition with Taylor series of the small shift d = a1 - a0: for |d| < 0.1 the
    truncation error is below 3e-19, i.e. at the level of double rounding; larger shifts
    fall back to libm. This replaces 18 of the 24 sin/cos calls of an RK4 step (profiled:
    they were most of the simulator's time).
    """
    d = a1 - a0
    if abs(d) < 0.1:
        d2 = d * d
        sd = d * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0 * (1.0 - d2 / 42.0 * (1.0 - d2 / 72.0))))
        cd = 1.0 - d2 / 2.0 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0 * (1.0 - d2 / 56.0 * (1.0 - d2 / 90.0))))
        s0 = trig[2 * i]
        c0 = trig[2 * i + 1]
        out[2 * i] = s0 * cd + c0 * sd
        out[2 * i + 1] = c0 * cd - s0 * sd
    else:
        out[2 * i] = math.sin(a1)
        out[2 * i + 1] = math.cos(a1)


@njit(inline="always")
def shift_euler(x: np.ndarray, trig: np.ndarray, xs: np.ndarray, ts: np.ndarray) -> None:
    """sin/cos of the stage state's Euler angles ``xs`` into ``ts[6]``, from those of ``x`` in ``trig``."""
    _shift(trig, 0, x[ROLL], xs[ROLL], ts)
    _shift(trig, 1, x[PITCH], xs[PITCH], ts)
    _shift(trig, 2, x[YAW], xs[YAW], ts)


@njit(inline="always")
def stage_state(xs: np.ndarray, x: np.ndarray, a: float, k: np.ndarray, n: int) -> None:
    """An RK4 stage's state ``xs[:n] = x + a k`` (a = h/2 or h; ``n`` a constant, so loops unroll)."""
    for i in range(n):
        xs[i] = x[i] + a * k[i]


@njit(inline="always")
def rk4_combine(x: np.ndarray, trig: np.ndarray, work: np.ndarray, h: float, n: int) -> None:
    """Finish an RK4 step (Eq. C.5): ``x[:n] += h/6 (k1 + 2 k2 + 2 k3 + k4)`` from ``work``, and its trig."""
    k1 = work[0]
    k2 = work[1]
    k3 = work[2]
    k4 = work[3]
    xs = work[4]
    ts = work[5]
    for i in range(n):
        xs[i] = x[i] + (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    shift_euler(x, trig, xs, ts)
    for i in range(n):
        x[i] = xs[i]
    for i in range(6):
        trig[i] = ts[i]


@njit
def _stage(x: np.ndarray, trig: np.ndarray, xs: np.ndarray, ts: np.ndarray, u: np.ndarray, vp: np.ndarray,
           k: np.ndarray) -> None:
    shift_euler(x, trig, xs, ts)
    rhs_trig(xs, ts[0], ts[1], ts[2], ts[3], ts[4], ts[5], u, vp, k)


@njit
def rk4_step_trig(x: np.ndarray, trig: np.ndarray, u: np.ndarray, vp: np.ndarray, h: float,
                  work: np.ndarray) -> None:
    """RK4 step (Appendix C, Eq. C.1-C.5) that also carries ``trig[6]`` = sin/cos of x's Euler angles.

    Args:
        x: state [12], updated in place.
        trig: (sin, cos) of roll, pitch, yaw of ``x``, updated in place.
        u: held inputs [8]. vp: vehicle parameters. h: step [s].
        work: scratch [6, 12] (k1..k4, the stage state, the stage trig).
    """
    k1 = work[0]
    k2 = work[1]
    k3 = work[2]
    k4 = work[3]
    xs = work[4]
    ts = work[5]
    rhs_trig(x, trig[0], trig[1], trig[2], trig[3], trig[4], trig[5], u, vp, k1)
    stage_state(xs, x, 0.5 * h, k1, N_STATE)
    _stage(x, trig, xs, ts, u, vp, k2)
    stage_state(xs, x, 0.5 * h, k2, N_STATE)
    _stage(x, trig, xs, ts, u, vp, k3)
    stage_state(xs, x, h, k3, N_STATE)
    _stage(x, trig, xs, ts, u, vp, k4)
    rk4_combine(x, trig, work, h, N_STATE)


@njit
def rk4_step(x: np.ndarray, u: np.ndarray, vp: np.ndarray, h: float, work: np.ndarray) -> None:
    """Advance ``x`` in place by one RK4 step of ``h`` seconds (Appendix C, Eq. C.1-C.5).

    Args:
        x: state [12], updated in place.
        u: held inputs [8].
        vp: vehicle parameters.
        h: step [s].
        work: scratch [7, 12], so the loop never allocates.
    """
    trig = work[6]
    _trig_of(x, trig)
    rk4_step_trig(x, trig, u, vp, h, work)


@njit
def _trig_of(x: np.ndarray, trig: np.ndarray) -> None:
    trig[0] = math.sin(x[ROLL])
    trig[1] = math.cos(x[ROLL])
    trig[2] = math.sin(x[PITCH])
    trig[3] = math.cos(x[PITCH])
    trig[4] = math.sin(x[YAW])
    trig[5] = math.cos(x[YAW])


@njit
def advance(x: np.ndarray, u: np.ndarray, vp: np.ndarray, dt: float, substeps: int, work: np.ndarray) -> None:
    """One control step: ``substeps`` RK4 steps of ``dt / substeps`` with ground contact, then wrap.

    Ground (physics.md): the vehicle cannot go below z = 0; at contact z and the
    downward speed are clamped after every substep. ``work`` is scratch [7, 12].
    """
    h = dt / substeps
    trig = work[6]
    _trig_of(x, trig)
    for _ in range(substeps):
        rk4_step_trig(x, trig, u, vp, h, work)
        if x[Z] < 0.0:
            x[Z] = 0.0
            if x[VZ] < 0.0:
                x[VZ] = 0.0
    x[ROLL] = wrap_angle(x[ROLL])
    x[PITCH] = wrap_angle(x[PITCH])
    x[YAW] = wrap_angle(x[YAW])
