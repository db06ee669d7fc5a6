"""Private numba kernel: the closed loop of one candidate, and the batch over candidates.

Only arrays and scalars come in (packed by ``sim.engine``; layouts in
``sim._layout``). One control step of ``dt``: mission logic and abort rules,
Dryden gust, rotor inflow, cascade PID, mixer, rotor forces and source SWL
from the tables (held over the step), cost accumulators, then ``substeps``
RK4 steps of the rigid body. One abort code per candidate, set once.
"""

from __future__ import annotations

import hashlib
import math
import os
from pathlib import Path

import numba as nb
import numpy as np

from sim._jit import njit
from sim._layout import (
    ABORT_ALTITUDE,
    ABORT_ATTITUDE,
    ABORT_DISTANCE,
    ABORT_INVALID_GAINS,
    ABORT_NO_MOVEMENT,
    ABORT_NO_PROGRESS,
    ABORT_NON_FINITE,
    ABORT_NONE,
    CP_KAPPA,
    CP_RPM_MAX,
    M_FINAL_DIST,
    M_MEAN_POWER,
    M_MEAN_SWL,
    M_MISSION_TIME,
    M_PEAK_POWER,
    M_PEAK_SWL,
    M_STEPS,
    M_VINF_CLAMPED,
    M_WP_REACHED,
    N_INPUT,
    N_PID,
    N_STATE,
    PITCH,
    REC_P,
    REC_PITCH,
    REC_POWER,
    REC_Q,
    REC_R,
    REC_ROLL,
    REC_RPM1,
    REC_SWL,
    REC_T,
    REC_THRUST,
    REC_VX,
    REC_VY,
    REC_VZ,
    REC_WP,
    REC_WX,
    REC_WY,
    REC_WZ,
    REC_X,
    REC_Y,
    REC_YAW,
    REC_Z,
    ROLL,
    SP_AUGMENT,
    SP_BOX_XMAX,
    SP_BOX_XMIN,
    SP_BOX_YMAX,
    SP_BOX_YMIN,
    SP_BOX_ZMAX,
    SP_DT,
    SP_END_R,
    SP_FIRST_WP_T,
    SP_HORIZON,
    SP_MARGIN,
    SP_MIN_ALT_FT,
    SP_N_STEPS,
    SP_NOISE_P,
    SP_NOMOVE_EPS,
    SP_NOMOVE_T,
    SP_SUBSTEPS,
    SP_SWITCH_R,
    SP_TURB_ON,
    SP_V_FLOOR,
    SP_W20,
    T_ATTITUDE_OSC,
    T_COMPLETION,
    T_FINAL_DISTANCE,
    T_MISSION_TIME,
    T_NO_MOVEMENT,
    T_NOISE,
    T_OVERSHOOT,
    T_POWER,
    T_THRUST_OSC,
    U_MX,
    U_MY,
    U_MZ,
    U_OMEGA_DIFF,
    U_THRUST,
    U_WX,
    U_WY,
    U_WZ,
    VP_ARM,
    VP_R_HUB,
    VP_R_TIP,
    VP_RHO,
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
from sim.controller import cascade
from sim.dynamics import WORK_ROWS, advance
from sim.interp import bilinear
from sim.mixer import mix
from sim.turbulence import dryden_init, dryden_step

#: Modules whose njit functions this kernel (and ``controller``) call. Numba's disk cache keys a
#: function only on its own file, so an edit to a callee would otherwise leave a stale kernel.
_DEPENDENCIES = ("_layout.py", "dynamics.py", "controller.py", "mixer.py", "turbulence.py", "_kernel.py")
_CALLERS = ("_kernel", "controller")


def _drop_stale_cache() -> None:
    """Delete the cached kernel when any module it calls into has changed (best effort)."""
    here = Path(__file__).resolve().parent
    digest = hashlib.sha256(b"".join((here / name).read_bytes() for name in _DEPENDENCIES)).hexdigest()
    env_dir = os.environ.get("NUMBA_CACHE_DIR")
    cache_dirs = [here / "__pycache__"] + ([Path(env_dir)] if env_dir else [])
    for cache_dir in cache_dirs:
        stamp = cache_dir / "_kernel.deps.sha256"
        try:
            if stamp.exists() and stamp.read_text() == digest:
                continue
            if cache_dir.exists():
                for caller in _CALLERS:
                    for f in cache_dir.rglob(f"{caller}.*.nb[ic]"):
                        f.unlink(missing_ok=True)
                stamp.write_text(digest)
        except OSError:
            pass


_drop_stale_cache()

RPM_TO_RAD_S = 2.0 * math.pi / 60.0
LN10_OVER_10 = math.log(10.0) / 10.0
HALF_PI = 0.5 * math.pi


@njit
def _overshoot(ov: np.ndarray, j: int, x: np.ndarray, wps: np.ndarray, seg_u: np.ndarray,
               seg_c: np.ndarray) -> None:
    """Excess of the position past waypoint ``j`` along its approach direction (Table 3, C_os).

    Motion that is progress towards waypoint ``j + 1`` is not counted: the projection on
    the next segment, scaled by ``seg_c[j] = max(0, u_j . u_{j+1})``, is subtracted.
    """
    dx = x[X] - wps[j, 0]
    dy = x[Y] - wps[j, 1]
    dz = x[Z] - wps[j, 2]
    e = dx * seg_u[j, 0] + dy * seg_u[j, 1] + dz * seg_u[j, 2]
    if j + 1 < wps.shape[0] and seg_c[j] > 0.0:
        nxt = dx * seg_u[j + 1, 0] + dy * seg_u[j + 1, 1] + dz * seg_u[j + 1, 2]
        if nxt > 0.0:
            e -= seg_c[j] * nxt
    if e > ov[j]:
        ov[j] = e


@njit
def simulate_one(g: np.ndarray, noise: np.ndarray, wps: np.ndarray, seg_u: np.ndarray, seg_c: np.ndarray,
                 start: np.ndarray, vp: np.ndarray, cp: np.ndarray, sp: np.ndarray,
                 rot_t: np.ndarray, rot_q: np.ndarray, rot_rpm_step: float, rot_v_step: float,
                 swl: np.ndarray, swl_zeta_step: float, swl_rpm_step: float,
                 terms: np.ndarray, metrics: np.ndarray, rec: np.ndarray, record: bool) -> int:
    """Fly one candidate; fill ``terms[9]`` (raw, unweighted), ``metrics[9]``; return the abort code."""
    dt = sp[SP_DT]
    nsub = int(sp[SP_SUBSTEPS])
    nmax = int(sp[SP_N_STEPS])
    horizon = sp[SP_HORIZON]
    n_wp = wps.shape[0]
    rot_v_max = (rot_t.shape[1] - 1) * rot_v_step
    rpm_max = cp[CP_RPM_MAX]
    kappa = cp[CP_KAPPA]
    arm = vp[VP_ARM]
    p_exp = sp[SP_NOISE_P]
    p_is_12 = p_exp == 12.0  # the paper's p: three multiplications instead of pow
    turb = sp[SP_TURB_ON] > 0.0
    augment = sp[SP_AUGMENT] > 0.0

    x = np.zeros(N_STATE)
    xprev = np.zeros(N_STATE)
    x[X] = start[0]
    x[Y] = start[1]
    x[Z] = start[2]
    u = np.zeros(N_INPUT)
    ps = np.zeros((N_PID, 4))
    work = np.zeros((WORK_ROWS, N_STATE))
    cmd = np.zeros(4)
    rpm = np.zeros(4)
    wind = np.zeros(3)
    ts = np.zeros(5)
    ov = np.zeros(n_wp)

    abort = ABORT_NONE
    for i in range(g.shape[0]):
        if not (g[i] >= 0.0 and g[i] < np.inf):
            abort = ABORT_INVALID_GAINS
    if turb:
        dryden_init(ts, noise[0])

    idx = 0
    reached = 0
    done = False
    moved = False
    t_f = horizon
    att_osc = 0.0
    thr_osc = 0.0
    energy = 0.0
    noise_sum = 0.0
    swl_sum = 0.0
    swl_max = 0.0
    p_max = 0.0
    clamped = 0
    prev_u1 = 0.0
    steps = 0
    xmin = sp[SP_BOX_XMIN] - sp[SP_MARGIN]
    xmax = sp[SP_BOX_XMAX] + sp[SP_MARGIN]
    ymin = sp[SP_BOX_YMIN] - sp[SP_MARGIN]
    ymax = sp[SP_BOX_YMAX] + sp[SP_MARGIN]
    zmax = sp[SP_BOX_ZMAX] + sp[SP_MARGIN]
    r_hub = vp[VP_R_HUB]
    r_tip = vp[VP_R_TIP]
    aug_a = 0.5 * vp[VP_RHO] * 2.0 * math.pi**2 * (r_tip * r_tip - r_hub * r_hub)
    aug_b = 0.5 * vp[VP_RHO] * 2.0 * math.pi**2 * math.log(r_tip / r_hub) if r_hub > 0.0 else 0.0

    for k in range(nmax if abort == ABORT_NONE else 0):
        t = k * dt
        # --- mission logic: switch at switch_r, end at end_r around the last waypoint
        ddx = x[X] - wps[idx, 0]
        ddy = x[Y] - wps[idx, 1]
        ddz = x[Z] - wps[idx, 2]
        dist = math.sqrt(ddx * ddx + ddy * ddy + ddz * ddz)
        if idx == n_wp - 1:
            if dist < sp[SP_END_R]:
                reached += 1
                done = True
                t_f = t
                break
        elif dist < sp[SP_SWITCH_R]:
            reached += 1
            idx += 1
        _overshoot(ov, idx, x, wps, seg_u, seg_c)
        if idx > 0:
            _overshoot(ov, idx - 1, x, wps, seg_u, seg_c)
        if t >= sp[SP_NOMOVE_T] and not moved:
            abort = ABORT_NO_MOVEMENT
            break
        if reached == 0 and t >= sp[SP_FIRST_WP_T]:
            abort = ABORT_NO_PROGRESS
            break

        # --- gust for this step (applied in this step, not the next)
        if turb:
            vair = math.sqrt(x[VX] * x[VX] + x[VY] * x[VY] + x[VZ] * x[VZ])
            dryden_step(ts, noise[k + 1], x[Z], max(vair, sp[SP_V_FLOOR]), sp[SP_W20],
                        sp[SP_MIN_ALT_FT], dt, wind)

        # --- rotor inflow: (v - wind) along the body z axis, clamped to the table
        sphi = math.sin(x[ROLL])
        cphi = math.cos(x[ROLL])
        sth = math.sin(x[PITCH])
        cth = math.cos(x[PITCH])
        spsi = math.sin(x[YAW])
        cpsi = math.cos(x[YAW])
        bzx = cpsi * sth * cphi + spsi * sphi
        bzy = spsi * sth * cphi - cpsi * sphi
        bzz = cth * cphi
        vin = (x[VX] - wind[0]) * bzx + (x[VY] - wind[1]) * bzy + (x[VZ] - wind[2]) * bzz
        if vin < 0.0:
            vin = 0.0
            clamped += 1
        elif vin > rot_v_max:
            vin = rot_v_max
            clamped += 1

        # --- controller, mixer, rotor forces (held over the step)
        cascade(x, wps[idx, 0], wps[idx, 1], wps[idx, 2], wps[idx, 3], g, cp, vp, ps, dt, cmd)
        mix(cmd[0], cmd[1], cmd[2], cmd[3], arm, kappa, rot_t, rot_rpm_step, rot_v_step, vin, rpm_max, rpm)
        zeta = math.acos(min(1.0, max(-1.0, bzz)))
        t_sum = 0.0
        yaw_m = 0.0
        om_diff = 0.0
        power = 0.0
        pw = 0.0
        t1 = 0.0
        t2 = 0.0
        t3 = 0.0
        t4 = 0.0
        for i in range(4):
            ti = bilinear(rot_t, rpm[i], rot_rpm_step, vin, rot_v_step)
            qi = bilinear(rot_q, rpm[i], rot_rpm_step, vin, rot_v_step)
            wi = rpm[i] * RPM_TO_RAD_S
            if augment:
                # paper Eq. 12-14, opt-in (R1 = hub, R2 = tip)
                ti += aug_a * wind[2] * wi
                if wi > 1.0:
                    ti += aug_b * wind[2] / wi * (wind[0] * wind[0] + wind[1] * wind[1])
            sgn = 1.0 if (i == 0 or i == 2) else -1.0
            yaw_m += sgn * qi
            om_diff += sgn * wi
            t_sum += ti
            power += qi * wi
            pw += math.exp(LN10_OVER_10 * bilinear(swl, zeta, swl_zeta_step, rpm[i], swl_rpm_step))
            if i == 0:
                t1 = ti
            elif i == 1:
                t2 = ti
            elif i == 2:
                t3 = ti
            else:
                t4 = ti
        s_db = 10.0 * math.log10(pw)
        u[U_THRUST] = t_sum
        u[U_MX] = arm * (t4 - t2)
        u[U_MY] = arm * (t3 - t1)
        u[U_MZ] = yaw_m
        u[U_OMEGA_DIFF] = om_diff
        u[U_WX] = wind[0]
        u[U_WY] = wind[1]
        u[U_WZ] = wind[2]

        if record:
            rec[k, REC_T] = t
            rec[k, REC_X] = x[X]
            rec[k, REC_Y] = x[Y]
            rec[k, REC_Z] = x[Z]
            rec[k, REC_VX] = x[VX]
            rec[k, REC_VY] = x[VY]
            rec[k, REC_VZ] = x[VZ]
            rec[k, REC_ROLL] = x[ROLL]
            rec[k, REC_PITCH] = x[PITCH]
            rec[k, REC_YAW] = x[YAW]
            rec[k, REC_P] = x[P]
            rec[k, REC_Q] = x[Q]
            rec[k, REC_R] = x[R]
            for i in range(4):
                rec[k, REC_RPM1 + i] = rpm[i]
            rec[k, REC_THRUST] = t_sum
            rec[k, REC_POWER] = power
            rec[k, REC_SWL] = s_db
            rec[k, REC_WX] = wind[0]
            rec[k, REC_WY] = wind[1]
            rec[k, REC_WZ] = wind[2]
            rec[k, REC_WP] = idx

        # --- cost accumulators: integrals in time (x dt); total variations need no dt
        energy += power * dt
        if power > p_max:
            p_max = power
        swl_sum += s_db
        if s_db > swl_max:
            swl_max = s_db
        sp_db = s_db if s_db > 0.0 else 0.0
        if p_is_12:
            s4 = sp_db * sp_db
            s4 = s4 * s4
            noise_sum += s4 * s4 * s4 * dt
        else:
            noise_sum += sp_db**p_exp * dt
        if k > 0:
            thr_osc += abs(cmd[0] - prev_u1)
        prev_u1 = cmd[0]

        for i in range(N_STATE):
            xprev[i] = x[i]
        advance(x, u, vp, dt, nsub, work)
        steps += 1

        finite = True
        for i in range(N_STATE):
            if not math.isfinite(x[i]):
                finite = False
        if not finite:
            for i in range(N_STATE):
                x[i] = xprev[i]
            abort = ABORT_NON_FINITE
            break
        att_osc += abs(x[ROLL] - xprev[ROLL]) + abs(x[PITCH] - xprev[PITCH])
        if abs(x[ROLL]) > HALF_PI or abs(x[PITCH]) > HALF_PI:
            abort = ABORT_ATTITUDE
            break
        if x[Z] > zmax:
            abort = ABORT_ALTITUDE
            break
        if x[X] < xmin or x[X] > xmax or x[Y] < ymin or x[Y] > ymax:
            abort = ABORT_DISTANCE
            break
        if not moved:
            mx = x[X] - start[0]
            my = x[Y] - start[1]
            mz = x[Z] - start[2]
            if mx * mx + my * my + mz * mz >= sp[SP_NOMOVE_EPS] ** 2:
                moved = True

    if not done:
        t_f = horizon
    lx = x[X] - wps[n_wp - 1, 0]
    ly = x[Y] - wps[n_wp - 1, 1]
    lz = x[Z] - wps[n_wp - 1, 2]
    final_dist = math.sqrt(lx * lx + ly * ly + lz * lz)
    ov_sum = 0.0
    for j in range(n_wp):
        ov_sum += ov[j]
    terms[T_MISSION_TIME] = t_f
    terms[T_FINAL_DISTANCE] = final_dist  # shaped by gamma_d in sim.cost
    terms[T_ATTITUDE_OSC] = att_osc
    terms[T_THRUST_OSC] = thr_osc
    terms[T_COMPLETION] = (n_wp - reached) / n_wp
    terms[T_OVERSHOOT] = ov_sum
    terms[T_POWER] = energy
    terms[T_NOISE] = noise_sum + (swl_max if steps > 0 else 0.0)
    terms[T_NO_MOVEMENT] = 1.0 if abort in (ABORT_NO_MOVEMENT, ABORT_INVALID_GAINS) else 0.0
    metrics[M_MISSION_TIME] = t_f
    metrics[M_WP_REACHED] = reached
    metrics[M_FINAL_DIST] = final_dist
    metrics[M_MEAN_POWER] = energy / (steps * dt) if steps > 0 else 0.0
    metrics[M_PEAK_POWER] = p_max
    metrics[M_MEAN_SWL] = swl_sum / steps if steps > 0 else 0.0
    metrics[M_PEAK_SWL] = swl_max
    metrics[M_VINF_CLAMPED] = clamped
    metrics[M_STEPS] = steps
    return abort


@njit(parallel=True)
def run_batch(gains: np.ndarray, noise: np.ndarray, wps: np.ndarray, seg_u: np.ndarray, seg_c: np.ndarray,
              start: np.ndarray, vp: np.ndarray, cp: np.ndarray, sp: np.ndarray,
              rot_t: np.ndarray, rot_q: np.ndarray, rot_rpm_step: float, rot_v_step: float,
              swl: np.ndarray, swl_zeta_step: float, swl_rpm_step: float,
              terms: np.ndarray, metrics: np.ndarray, aborts: np.ndarray, rec: np.ndarray,
              record: bool) -> None:
    """All candidates, one per ``prange`` iteration; each writes only its own rows.

    Args:
        gains: [B, 15]. noise: [B, n_steps + 1, 5] (or [B, 1, 5] with turbulence off).
        terms, metrics: outputs [B, 9]. aborts: output [B] (int64).
        rec: trace buffer [B, n_steps, N_REC] when ``record``, else any [1, 1, N_REC].
    """
    for b in nb.prange(gains.shape[0]):
        rb = rec[b] if record else rec[0]
        aborts[b] = simulate_one(gains[b], noise[b], wps, seg_u, seg_c, start, vp, cp, sp, rot_t, rot_q,
                                 rot_rpm_step, rot_v_step, swl, swl_zeta_step, swl_rpm_step,
                                 terms[b], metrics[b], rb, record)
