"""Mixer: collective thrust and body moments -> four rotor speeds (paper Section 2.2).

One consistent rotor model (physics.md, Mixer): the allocation
``T = A^-1 u`` uses the "+" geometry of Eq. 5-8 with the yaw row
``u4 = kappa (T1 - T2 + T3 - T4)``, where ``kappa = k_Q / k_T = Q / T`` of the
rotor table at hover (V_inf = 0). Each rotor thrust is then inverted exactly
on the same table at the current inflow, so the rotors produce the commanded
thrust and roll/pitch moments exactly (when unsaturated); the yaw moment the
rotors produce is ``sum(+-Q_i)`` from the table, which differs from the
command only by the variation of Q/T away from hover (the yaw PID absorbs it).
Saturation (as PX4 does): roll and pitch come before the collective, which is
shifted so that every rotor is feasible (the moments are scaled only if they
alone exceed the rotors' range); then the yaw share is reduced; finally each
rotor thrust is clipped to [T(0), T(max_rpm)] at the current inflow.

Rotor numbering: 1 at +x, 2 at -y, 3 at -x, 4 at +y; rotors 1 and 3 enter the
yaw sum with +, 2 and 4 with -.
"""

from __future__ import annotations

import math

import numpy as np

from sim._jit import njit
from sim.interp import bilinear, cell, clamp_index, lerp


@njit
def invert_thrust(thrust_tab: np.ndarray, rpm_step: float, v_step: float, v_inf: float,
                  target: float, rpm_max: float) -> float:
    """RPM at which the table gives ``target`` thrust at inflow ``v_inf`` (exact inverse of bilinear).

    At fixed V_inf the bilinear table is piecewise linear in RPM with breaks on the
    grid, so locating the grid row and one linear solve invert it exactly.
    The result is clipped to [0, rpm_max]; thrust is assumed non-decreasing in RPM.
    """
    n_r, n_v = thrust_tab.shape
    j, wy = cell(clamp_index(v_inf / v_step, n_v), n_v)
    kmax = math.ceil(rpm_max / rpm_step - 1e-9)
    if kmax > n_r - 1:
        kmax = n_r - 1
    t_lo = lerp(thrust_tab[0, j], thrust_tab[0, j + 1], wy)
    if target <= t_lo:
        return 0.0
    t_hi = lerp(thrust_tab[kmax, j], thrust_tab[kmax, j + 1], wy)
    if target >= t_hi:
        return min(kmax * rpm_step, rpm_max)
    # T ~ rpm^2: start next to the answer and walk (one or two rows), instead of bisecting
    k = int(kmax * math.sqrt((target - t_lo) / (t_hi - t_lo)))
    if k > kmax - 1:
        k = kmax - 1
    t_k = lerp(thrust_tab[k, j], thrust_tab[k, j + 1], wy)
    while k > 0 and t_k > target:
        k -= 1
        t_k = lerp(thrust_tab[k, j], thrust_tab[k, j + 1], wy)
    t_n = lerp(thrust_tab[k + 1, j], thrust_tab[k + 1, j + 1], wy)
    while k < kmax - 1 and t_n <= target:
        k += 1
        t_k = t_n
        t_n = lerp(thrust_tab[k + 1, j], thrust_tab[k + 1, j + 1], wy)
    lo = k
    t_lo = t_k
    t_hi = t_n
    rpm = (lo + (target - t_lo) / (t_hi - t_lo)) * rpm_step
    return min(rpm, rpm_max)


@njit
def mix(u1: float, u2: float, u3: float, u4: float, arm: float, kappa: float, thrust_tab: np.ndarray,
        rpm_step: float, v_step: float, v_inf: float, rpm_max: float, rpm_out: np.ndarray,
        rpm_min: float = 0.0) -> None:
    """Allocate (u1 [N], u2, u3, u4 [N m]) to rotor speeds ``rpm_out[4]`` [RPM].

    Args:
        u1..u4: collective thrust and roll, pitch, yaw moments.
        arm: l [m].
        kappa: Q/T of the rotor near hover [m].
        thrust_tab, rpm_step, v_step: the rotor table's thrust and grid steps.
        v_inf: axial inflow [m/s], already clamped to the table.
        rpm_max: rotor speed limit [RPM].
        rpm_out: output [4].
        rpm_min: rotor speed floor [RPM] (the realistic preset's idle; the paper's is 0).
    """
    quarter = 0.25 * u1
    b1 = quarter - u3 / (2.0 * arm)
    b2 = quarter - u2 / (2.0 * arm)
    b3 = quarter + u3 / (2.0 * arm)
    b4 = quarter + u2 / (2.0 * arm)
    y = u4 / (4.0 * kappa)
    t_max = bilinear(thrust_tab, rpm_max, rpm_step, v_inf, v_step)
    t_min = bilinear(thrust_tab, rpm_min, rpm_step, v_inf, v_step)
    # roll/pitch before collective: shift the collective (or, if the moments alone do not
    # fit, scale them) so that every rotor is feasible; keeps attitude authority at full thrust
    hi = max(max(b1, b2), max(b3, b4))
    lo = min(min(b1, b2), min(b3, b4))
    span = t_max - t_min
    if hi - lo > span:
        sc = span / (hi - lo)
        b1 = quarter + (b1 - quarter) * sc
        b2 = quarter + (b2 - quarter) * sc
        b3 = quarter + (b3 - quarter) * sc
        b4 = quarter + (b4 - quarter) * sc
        lo = min(min(b1, b2), min(b3, b4))
        shift = t_min - lo
    elif hi > t_max:
        shift = t_max - hi
    elif lo < t_min:
        shift = t_min - lo
    else:
        shift = 0.0
    b1 += shift
    b2 += shift
    b3 += shift
    b4 += shift
    # yaw gives way first: largest share f in [0, 1] that keeps every rotor feasible
    f = 1.0
    for k in range(4):
        b = b1 if k == 0 else (b2 if k == 1 else (b3 if k == 2 else b4))
        sy = y if (k == 0 or k == 2) else -y
        t = b + sy
        if t > t_max and sy > 0.0:
            f = min(f, max(0.0, (t_max - b) / sy))
        elif t < t_min and sy < 0.0:
            f = min(f, max(0.0, (t_min - b) / sy))
    for k in range(4):
        b = b1 if k == 0 else (b2 if k == 1 else (b3 if k == 2 else b4))
        sy = f * y if (k == 0 or k == 2) else -f * y
        t = b + sy
        if t > t_max:
            t = t_max
        elif t < t_min:
            t = t_min
        rpm = invert_thrust(thrust_tab, rpm_step, v_step, v_inf, t, rpm_max)
        rpm_out[k] = rpm if rpm > rpm_min else rpm_min
