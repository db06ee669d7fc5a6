"""Cascade PID controller (paper Section 2.2; physics.md, Controller).

Per control step: position -> desired horizontal velocity; altitude -> desired
vertical speed; horizontal speed (error rotated into the yaw-setpoint frame) ->
desired pitch and roll; vertical speed -> thrust correction on top of the hover
feed-forward; attitude -> body moments. Each PID differentiates the measurement
(no setpoint kick), may low-pass the derivative, integrates conditionally
(not while the output is saturated in the error's direction) and clamps the
integral contribution to a fraction of the loop's output limit.

The PID state ``ps[N_PID, 4]`` and the index layouts are in ``sim._layout``.
"""

from __future__ import annotations

import math

import numpy as np

from sim._jit import njit
from sim._layout import (
    CP_DFILT_ALPHA,
    CP_FF_CAP,
    CP_ICLAMP_FRAC,
    CP_MOMENT_MAX_RP,
    CP_MOMENT_MAX_YAW,
    CP_THRUST_MAX,
    CP_TILT_MAX,
    CP_TILT_VECTOR,
    CP_VMAX_V,
    CP_YAW_KD,
    CP_YAW_KI,
    CP_YAW_KP,
    CP_YAW_SP,
    G_ALT,
    G_ATT,
    G_HSP,
    G_POS,
    G_VSP,
    PID_ALT,
    PID_HSPF,
    PID_HSPL,
    PID_PITCH,
    PID_POSX,
    PID_POSY,
    PID_ROLL,
    PID_VSP,
    PID_YAW,
    PITCH,
    PS_DFILT,
    PS_INIT,
    PS_INT,
    PS_PREV,
    ROLL,
    VP_G,
    VP_MASS,
    VX,
    VY,
    VZ,
    YAW,
    X,
    Y,
    Z,
)
from sim.interp import wrap_angle
from sim.realistic import limit_tilt


@njit
def _derivative(ps: np.ndarray, j: int, meas: float, dt: float, alpha: float, wrap: bool) -> float:
    """Filtered -d(measurement)/dt; zero on the first call (no kick)."""
    if ps[j, PS_INIT] == 0.0:
        ps[j, PS_PREV] = meas
        ps[j, PS_DFILT] = 0.0
        ps[j, PS_INIT] = 1.0
    diff = meas - ps[j, PS_PREV]
    if wrap:
        diff = wrap_angle(diff)
    d = alpha * ps[j, PS_DFILT] - (1.0 - alpha) * diff / dt
    ps[j, PS_DFILT] = d
    ps[j, PS_PREV] = meas
    return d


@njit
def _integral_candidate(ps: np.ndarray, j: int, e: float, ki: float, ilim: float, dt: float) -> float:
    """Integral after this step's error, clamped so that |ki * I| <= ilim."""
    if ki <= 0.0:
        return 0.0
    i_new = ps[j, PS_INT] + e * dt
    cap = ilim / ki
    if i_new > cap:
        i_new = cap
    elif i_new < -cap:
        i_new = -cap
    return i_new


@njit
def pid(ps: np.ndarray, j: int, e: float, meas: float, kp: float, ki: float, kd: float,
        lo: float, hi: float, ilim: float, dt: float, alpha: float, wrap: bool) -> float:
    """One PID update with conditional integration; returns the output saturated to [lo, hi].

    Args:
        ps: PID states [N_PID, 4]; row ``j`` is updated.
        e: error (setpoint - measurement).
        meas: measurement, differentiated (derivative on measurement).
        kp, ki, kd: gains.
        lo, hi: output limits.
        ilim: limit of |ki * integral|.
        dt: step [s].
        alpha: derivative filter coefficient tau / (tau + dt); 0 = no filter.
        wrap: wrap the measurement difference to [-pi, pi) (angles).
    """
    d = _derivative(ps, j, meas, dt, alpha, wrap)
    i_new = _integral_candidate(ps, j, e, ki, ilim, dt)
    out = kp * e + ki * i_new + kd * d
    if (out > hi and e > 0.0) or (out < lo and e < 0.0):
        # conditional integration: hold the integrator while saturated in e's direction
        i_new = ps[j, PS_INT] if ki > 0.0 else 0.0
        out = kp * e + ki * i_new + kd * d
    ps[j, PS_INT] = i_new
    if out > hi:
        out = hi
    elif out < lo:
        out = lo
    return out


@njit
def cascade(x: np.ndarray, tx: float, ty: float, tz: float, vmax_h: float, g: np.ndarray,
            cp: np.ndarray, vp: np.ndarray, ps: np.ndarray, dt: float, cmd: np.ndarray) -> None:
    """Compute ``cmd[:4] = (u1 thrust [N], u2, u3, u4 moments [N m])`` for one control step.

    ``cmd[4]`` is set to 1.0 when the tilt command was limited this step (per axis, or the
    thrust direction's total tilt when ``cp[CP_TILT_VECTOR]``, the realistic preset), else 0.0.

    Args:
        x: vehicle state [12].
        tx, ty, tz: active waypoint [m].
        vmax_h: horizontal speed limit of this waypoint [m/s].
        g: the 15 gains (pos, alt, att, hsp, vsp; Kp, Ki, Kd each).
        cp: controller parameters (``sim._layout`` CP_*).
        vp: vehicle parameters.
        ps: PID states, updated.
        dt: control step [s].
        cmd: output [5].
    """
    alpha = cp[CP_DFILT_ALPHA]
    frac = cp[CP_ICLAMP_FRAC]
    # 1. position -> desired horizontal velocity, norm-limited (conditional integration on the norm)
    kp, ki, kd = g[G_POS], g[G_POS + 1], g[G_POS + 2]
    ilim = frac * vmax_h
    ex = tx - x[X]
    ey = ty - x[Y]
    dxm = _derivative(ps, PID_POSX, x[X], dt, alpha, False)
    dym = _derivative(ps, PID_POSY, x[Y], dt, alpha, False)
    ix_new = _integral_candidate(ps, PID_POSX, ex, ki, ilim, dt)
    iy_new = _integral_candidate(ps, PID_POSY, ey, ki, ilim, dt)
    vxd = kp * ex + ki * ix_new + kd * dxm
    vyd = kp * ey + ki * iy_new + kd * dym
    n = math.sqrt(vxd * vxd + vyd * vyd)
    if n > vmax_h:
        if ex * vxd > 0.0:
            ix_new = ps[PID_POSX, PS_INT] if ki > 0.0 else 0.0
            vxd = kp * ex + ki * ix_new + kd * dxm
        if ey * vyd > 0.0:
            iy_new = ps[PID_POSY, PS_INT] if ki > 0.0 else 0.0
            vyd = kp * ey + ki * iy_new + kd * dym
        n = math.sqrt(vxd * vxd + vyd * vyd)
        if n > vmax_h:
            vxd *= vmax_h / n
            vyd *= vmax_h / n
    ps[PID_POSX, PS_INT] = ix_new
    ps[PID_POSY, PS_INT] = iy_new
    # 2. altitude -> desired vertical speed
    vmax_v = cp[CP_VMAX_V]
    vzd = pid(ps, PID_ALT, tz - x[Z], x[Z], g[G_ALT], g[G_ALT + 1], g[G_ALT + 2],
              -vmax_v, vmax_v, frac * vmax_v, dt, alpha, False)
    # 3. horizontal speed -> desired pitch/roll, in the frame of the yaw SETPOINT (as PX4)
    psi_sp = cp[CP_YAW_SP]
    c = math.cos(psi_sp)
    s = math.sin(psi_sp)
    evx = vxd - x[VX]
    evy = vyd - x[VY]
    ef = c * evx + s * evy
    el = -s * evx + c * evy
    mf = c * x[VX] + s * x[VY]
    ml = -s * x[VX] + c * x[VY]
    tilt = cp[CP_TILT_MAX]
    kp, ki, kd = g[G_HSP], g[G_HSP + 1], g[G_HSP + 2]
    pitch_d = pid(ps, PID_HSPF, ef, mf, kp, ki, kd, -tilt, tilt, frac * tilt, dt, alpha, False)
    # positive roll accelerates towards -y (Eq. 3), hence the sign
    roll_d = -pid(ps, PID_HSPL, el, ml, kp, ki, kd, -tilt, tilt, frac * tilt, dt, alpha, False)
    limited = abs(pitch_d) >= tilt or abs(roll_d) >= tilt
    if cp[CP_TILT_VECTOR] > 0.0:
        roll_d, pitch_d, scaled = limit_tilt(roll_d, pitch_d, tilt)
        limited = limited or scaled
    cmd[4] = 1.0 if limited else 0.0
    # 4. vertical speed -> thrust = hover feed-forward + correction, saturated to [0, 4 T_max]
    cc = math.cos(x[ROLL]) * math.cos(x[PITCH])
    cap = cp[CP_FF_CAP]
    factor = 1.0 / cc if cc > 1.0 / cap else cap
    ff = vp[VP_MASS] * vp[VP_G] * factor
    tmax = cp[CP_THRUST_MAX]
    corr = pid(ps, PID_VSP, vzd - x[VZ], x[VZ], g[G_VSP], g[G_VSP + 1], g[G_VSP + 2],
               -ff, tmax - ff, frac * tmax, dt, alpha, False)
    cmd[0] = ff + corr
    # 5. attitude -> body moments; yaw with the fixed set, target yaw setpoint
    mrp = cp[CP_MOMENT_MAX_RP]
    kp, ki, kd = g[G_ATT], g[G_ATT + 1], g[G_ATT + 2]
    cmd[1] = pid(ps, PID_ROLL, roll_d - x[ROLL], x[ROLL], kp, ki, kd, -mrp, mrp, frac * mrp,
                 dt, alpha, True)
    cmd[2] = pid(ps, PID_PITCH, pitch_d - x[PITCH], x[PITCH], kp, ki, kd, -mrp, mrp, frac * mrp,
                 dt, alpha, True)
    myaw = cp[CP_MOMENT_MAX_YAW]
    cmd[3] = pid(ps, PID_YAW, wrap_angle(psi_sp - x[YAW]), x[YAW], cp[CP_YAW_KP], cp[CP_YAW_KI],
                 cp[CP_YAW_KD], -myaw, myaw, frac * myaw, dt, alpha, True)
