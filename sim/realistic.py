"""The realistic preset's rigid body with motors, wind profile and tilt limit (docs/physics-realistic.md).

Extended state ``xr[16]`` (``sim._layout``): the paper's 12 (world position, velocity, Euler
angles, body rates) and the four rotor speeds w_i [rad/s]. Held over a control step (``hr``):
each rotor's thrust and torque coefficients at this step's true inflow (T_i = c_T,i w_i^2,
Q_i = c_Q,i w_i^2, taken from the rotor table at the step's start, so thrust follows the rotor
speed inside the RK4 substeps), the speed commands and the wind.

Per rotor (s_i = +1 for rotors 1 and 3, -1 for 2 and 4, as in the yaw sum of ``sim.mixer``):
    dw_i/dt = (w_cmd,i - w_i) / tau, clipped to [(-tau_max - Q_i) / J_r, (tau_max - Q_i) / J_r].
Body (I diagonal, D linear rate damping, Omega = sum s_i w_i):
    I_x p' = l (T_4 - T_2) - D_x p + J_r Omega q - (I_z - I_y) q r
    I_y q' = l (T_3 - T_1) - D_y q - J_r Omega p - (I_x - I_z) p r
    I_z r' = sum s_i (Q_i + J_r dw_i/dt) - D_z r - (I_y - I_x) p q
The motor torque Q_i + J_r dw_i/dt reacts on the body (the yaw kick of a rotor acceleration);
rotors 1 and 3 spin about -z (their drag reaction is +z), so the rotors' angular momentum is
-J_r Omega z and the gyroscopic moment -omega x H = J_r Omega (q, -p, 0). The paper preset keeps
the opposite sign (``sim.dynamics``) so that its figures do not move.
Translation: m v' = T b_z - 0.5 rho C_d A_k |v - w| (v - w)_k - m g e_z (areas per world axis).
"""

from __future__ import annotations

import math

import numpy as np

from sim._jit import njit
from sim._layout import (
    H_CQ,
    H_CT,
    H_WC,
    H_WIND,
    N_XR,
    PITCH,
    ROLL,
    RP_DAMP_X,
    RP_DAMP_Y,
    RP_DAMP_Z,
    RP_IMPACT_COS_TILT,
    RP_IMPACT_SPEED,
    RP_INV_TAU,
    RP_IX,
    RP_IY,
    RP_IZ,
    RP_JR,
    RP_KDRAG_X,
    RP_KDRAG_Y,
    RP_KDRAG_Z,
    RP_TORQUE_MAX,
    RP_WIND_6M,
    RP_WIND_DIR_X,
    RP_WIND_DIR_Y,
    RP_Z0,
    VP_ARM,
    VP_G,
    VP_MASS,
    VX,
    VY,
    VZ,
    W1,
    YAW,
    P,
    Q,
    R,
    Z,
)
from sim.dynamics import _trig_of, kinematics, rk4_combine, shift_euler, stage_state
from sim.interp import wrap_angle

#: Rows of the scratch array ``work[WORK_ROWS_REAL, 16]``: k1..k4, stage state, stage trig, trig.
WORK_ROWS_REAL = 7
WIND_REFERENCE_HEIGHT_M = 6.0
WIND_PROFILE_FLOOR_M = 1.0


@njit
def motor_rate(w: float, w_cmd: float, q_aero: float, rp: np.ndarray) -> float:
    """dw/dt of one rotor [rad/s^2]: first-order lag, clipped by the motor's torque limit."""
    wd = (w_cmd - w) * rp[RP_INV_TAU]
    jr = rp[RP_JR]
    hi = (rp[RP_TORQUE_MAX] - q_aero) / jr
    lo = (-rp[RP_TORQUE_MAX] - q_aero) / jr
    if wd > hi:
        wd = hi
    elif wd < lo:
        wd = lo
    return wd


@njit
def rhs_real(x: np.ndarray, sphi: float, cphi: float, sth: float, cth: float, spsi: float, cpsi: float,
             hr: np.ndarray, vp: np.ndarray, rp: np.ndarray, dx: np.ndarray) -> None:
    """Time derivative of ``xr[16]`` into ``dx[16]`` (module docstring), given sin/cos of the Euler angles."""
    p = x[P]
    q = x[Q]
    r = x[R]
    jr = rp[RP_JR]
    arm = vp[VP_ARM]
    thrust = 0.0
    mx = 0.0
    my = 0.0
    mz = 0.0
    omega = 0.0
    for i in range(4):
        w = x[W1 + i]
        w2 = w * w
        ti = hr[H_CT + i] * w2
        qi = hr[H_CQ + i] * w2
        wd = motor_rate(w, hr[H_WC + i], qi, rp)
        dx[W1 + i] = wd
        thrust += ti
        if i == 0:
            my -= arm * ti
            mz += qi + jr * wd
            omega += w
        elif i == 1:
            mx -= arm * ti
            mz -= qi + jr * wd
            omega -= w
        elif i == 2:
            my += arm * ti
            mz += qi + jr * wd
            omega += w
        else:
            mx += arm * ti
            mz -= qi + jr * wd
            omega -= w
    inv_m = 1.0 / vp[VP_MASS]
    bzx = cpsi * sth * cphi + spsi * sphi
    bzy = spsi * sth * cphi - cpsi * sphi
    bzz = cth * cphi
    vrx = x[VX] - hr[H_WIND]
    vry = x[VY] - hr[H_WIND + 1]
    vrz = x[VZ] - hr[H_WIND + 2]
    vr = math.sqrt(vrx * vrx + vry * vry + vrz * vrz)
    kinematics(x, sphi, cphi, sth, dx, 1.0 / cth)
    dx[VX] = (thrust * bzx - rp[RP_KDRAG_X] * vr * vrx) * inv_m
    dx[VY] = (thrust * bzy - rp[RP_KDRAG_Y] * vr * vry) * inv_m
    dx[VZ] = (thrust * bzz - rp[RP_KDRAG_Z] * vr * vrz) * inv_m - vp[VP_G]
    ix = rp[RP_IX]
    iy = rp[RP_IY]
    iz = rp[RP_IZ]
    jw = jr * omega
    dx[P] = (mx - rp[RP_DAMP_X] * p + jw * q - (iz - iy) * q * r) / ix
    dx[Q] = (my - rp[RP_DAMP_Y] * q - jw * p - (ix - iz) * p * r) / iy
    dx[R] = (mz - rp[RP_DAMP_Z] * r - (iy - ix) * p * q) / iz


@njit
def _stage(x: np.ndarray, trig: np.ndarray, xs: np.ndarray, ts: np.ndarray, hr: np.ndarray, vp: np.ndarray,
           rp: np.ndarray, k: np.ndarray) -> None:
    shift_euler(x, trig, xs, ts)
    rhs_real(xs, ts[0], ts[1], ts[2], ts[3], ts[4], ts[5], hr, vp, rp, k)


@njit
def rk4_real(x: np.ndarray, trig: np.ndarray, hr: np.ndarray, vp: np.ndarray, rp: np.ndarray, h: float,
             work: np.ndarray) -> None:
    """One RK4 step of ``h`` [s] of ``xr[16]`` in place, carrying ``trig[6]`` (as ``sim.dynamics``)."""
    k1 = work[0]
    k2 = work[1]
    k3 = work[2]
    k4 = work[3]
    xs = work[4]
    ts = work[5]
    rhs_real(x, trig[0], trig[1], trig[2], trig[3], trig[4], trig[5], hr, vp, rp, k1)
    stage_state(xs, x, 0.5 * h, k1, N_XR)
    _stage(x, trig, xs, ts, hr, vp, rp, k2)
    stage_state(xs, x, 0.5 * h, k2, N_XR)
    _stage(x, trig, xs, ts, hr, vp, rp, k3)
    stage_state(xs, x, h, k3, N_XR)
    _stage(x, trig, xs, ts, hr, vp, rp, k4)
    rk4_combine(x, trig, work, h, N_XR)


@njit
def advance_real(x: np.ndarray, hr: np.ndarray, vp: np.ndarray, rp: np.ndarray, dt: float, substeps: int,
                 airborne: bool, work: np.ndarray) -> bool:
    """One control step of ``xr[16]``; returns True on a ground impact (after take-off only).

    Ground contact as the paper's (z and the downward speed clamped after each substep); a
    contact faster than ``RP_IMPACT_SPEED`` or at more tilt than the threshold is an impact.
    Rotor speeds are kept non-negative.
    """
    h = dt / substeps
    trig = work[6]
    _trig_of(x, trig)
    impact = False
    for _ in range(substeps):
        rk4_real(x, trig, hr, vp, rp, h, work)
        if x[Z] < 0.0:
            if airborne and (x[VZ] < -rp[RP_IMPACT_SPEED] or trig[1] * trig[3] < rp[RP_IMPACT_COS_TILT]):
                impact = True
            x[Z] = 0.0
            if x[VZ] < 0.0:
                x[VZ] = 0.0
        for i in range(4):
            if x[W1 + i] < 0.0:
                x[W1 + i] = 0.0
    x[ROLL] = wrap_angle(x[ROLL])
    x[PITCH] = wrap_angle(x[PITCH])
    x[YAW] = wrap_angle(x[YAW])
    return impact


@njit
def mean_wind(z: float, rp: np.ndarray, wind: np.ndarray) -> None:
    """Add the mean wind at height ``z`` [m] to ``wind[3]``: log profile from 6 m (held below 1 m)."""
    v6 = rp[RP_WIND_6M]
    if v6 <= 0.0:
        return
    z0 = rp[RP_Z0]
    h = z if z > WIND_PROFILE_FLOOR_M else WIND_PROFILE_FLOOR_M
    v = v6 * math.log(h / z0) / math.log(WIND_REFERENCE_HEIGHT_M / z0)
    wind[0] += v * rp[RP_WIND_DIR_X]
    wind[1] += v * rp[RP_WIND_DIR_Y]


@njit
def limit_tilt(roll: float, pitch: float, tilt_max: float) -> tuple[float, float, bool]:
    """Scale (roll, pitch) so that the thrust direction's tilt acos(cos roll cos pitch) <= tilt_max.

    Keeps the command's direction; three Newton steps on the common scale factor (the exact
    root to about 1e-12 rad from the first-order guess). Returns (roll, pitch, limited).
    """
    c_lim = math.cos(tilt_max)
    c = math.cos(roll) * math.cos(pitch)
    if c >= c_lim:
        return roll, pitch, False
    s = tilt_max / math.acos(max(-1.0, min(1.0, c)))
    for _ in range(3):
        cr = math.cos(s * roll)
        cp = math.cos(s * pitch)
        f = cr * cp - c_lim
        df = -roll * math.sin(s * roll) * cp - pitch * cr * math.sin(s * pitch)
        if df == 0.0:
            break
        s -= f / df
    return s * roll, s * pitch, True
