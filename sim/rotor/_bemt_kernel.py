"""Numba kernels of the BEMT: per-annulus inflow-angle residual, bracketing and Brent.

Everything here takes flat arrays and scalars only (see `sim.rotor.bemt` for
the public wrapper and the notation). Propeller convention: Vx = V_inf + u is
the axial flow through the disc (u the axial induced velocity), Vy = Omega r - v
the tangential flow (v the swirl), tan(phi) = Vx / Vy, alpha = theta - phi.

Residual (Ning 2014's idea, written so it stays regular at hover V_inf = 0):

    R(phi) = sin(phi) / (1 + a) - lambda cos(phi) (1 + k'),   lambda = V_inf / (Omega r)

with k = sigma' c_n / (4 F sin^2 phi), k' = sigma' c_t / (4 F sin phi cos phi),
sigma' = B c / (2 pi r), and 1 / (1 + a) = 1 - k from axial momentum
(a = u / V_inf). When the rotor brakes the flow harder than momentum theory
allows (turbine-equivalent induction above 0.4), Buhl's empirical correction
replaces momentum. At hover lambda = 0 and the root is k = 1, i.e.
sigma' c_n = 4 F sin^2 phi, which is the hover BEMT of physics.md.
"""

from __future__ import annotations

import math

import numpy as np

from sim._jit import njit
from sim.interp import lerp, wrapped_cell

_EPS_PHI = 1e-6
_N_SCAN = 40
_BRENT_TOL = 1e-13
_BRENT_MAXITER = 100


@njit
def _polar(cl_tab, cd_tab, af0, af1, waf, alpha0, dalpha, alpha):
    """Cl, Cd blended between two airfoils (weight waf on af1) at alpha [rad]."""
    i, w = wrapped_cell(alpha, alpha0, dalpha, cl_tab.shape[1])
    cl0 = lerp(cl_tab[af0, i], cl_tab[af0, i + 1], w)
    cd0 = lerp(cd_tab[af0, i], cd_tab[af0, i + 1], w)
    if waf == 0.0:
        return cl0, cd0
    cl1 = lerp(cl_tab[af1, i], cl_tab[af1, i + 1], w)
    cd1 = lerp(cd_tab[af1, i], cd_tab[af1, i + 1], w)
    return lerp(cl0, cl1, waf), lerp(cd0, cd1, waf)


@njit
def _section(phi, lam, r, chord, theta, af0, af1, waf, cl_tab, cd_tab, alpha0, dalpha, B, R, Rhub):
    """Residual and the section quantities at inflow angle phi.

    Returns (residual, cn, ct, inv_1pa, kp) where inv_1pa = 1 / (1 + a).
    """
    s = math.sin(phi)
    c = math.cos(phi)
    cl, cd = _polar(cl_tab, cd_tab, af0, af1, waf, alpha0, dalpha, theta - phi)
    cn = cl * c - cd * s
    ct = cl * s + cd * c
    abs_s = abs(s)
    # Prandtl tip and hub loss; F -> 1 as phi -> 0, F > 0 strictly inside the blade.
    ftip = 0.5 * B * (R - r) / (r * abs_s)
    fhub = 0.5 * B * (r - Rhub) / (Rhub * abs_s)
    F = (2.0 / math.pi) ** 2 * math.acos(min(1.0, math.exp(-ftip))) * math.acos(min(1.0, math.exp(-fhub)))
    if F < 1e-12:
        F = 1e-12
    sigma = B * chord / (2.0 * math.pi * r)
    k = sigma * cn / (4.0 * F * s * s)
    kp = sigma * ct / (4.0 * F * s * c)
    if k >= -2.0 / 3.0:
        inv_1pa = 1.0 - k
    else:
        # Buhl (2005) empirical branch for the turbulent-wake (windmill-brake) state,
        # written for the turbine-equivalent K = -k; continuous with momentum at K = 2/3.
        K = -k
        g1 = 2.0 * F * K - (10.0 / 9.0 - F)
        g2 = max(2.0 * F * K - (4.0 / 3.0 - F) * F, 0.0)
        g3 = 2.0 * F * K - (25.0 / 9.0 - 2.0 * F)
        # g3 = 0 is a removable singularity of Buhl's formula (F = 5/6)
        a_t = 1.0 - 1.0 / (2.0 * math.sqrt(max(g2, 1e-12))) if abs(g3) < 1e-6 else (g1 - math.sqrt(g2)) / g3
        inv_1pa = 1.0 / (1.0 - a_t) if a_t < 1.0 - 1e-9 else 1e9
    res = s * inv_1pa - lam * c * (1.0 + kp)
    return res, cn, ct, inv_1pa, kp


@njit
def _brent(lo, hi, flo, fhi, lam, r, chord, theta, af0, af1, waf, cl_tab, cd_tab, alpha0, dalpha, B, R, Rhub):
    """Brent's method on a bracket [lo, hi] with f(lo) f(hi) < 0; returns the root."""
    a, b, fa, fb = lo, hi, flo, fhi
    if abs(fa) < abs(fb):
        a, b, fa, fb = b, a, fb, fa
    c, fc = a, fa
    d = b - a
    mflag = True
    for _ in range(_BRENT_MAXITER):
        if fb == 0.0 or abs(b - a) < _BRENT_TOL:
            return b
        if fa != fc and fb != fc:
            s = (
                a * fb * fc / ((fa - fb) * (fa - fc))
                + b * fa * fc / ((fb - fa) * (fb - fc))
                + c * fa * fb / ((fc - fa) * (fc - fb))
            )
        else:
            s = b - fb * (b - a) / (fb - fa)
        q = (3.0 * a + b) / 4.0
        cond1 = not ((q < s < b) or (b < s < q))
        cond2 = mflag and abs(s - b) >= abs(b - c) / 2.0
        cond3 = (not mflag) and abs(s - b) >= abs(c - d) / 2.0
        cond4 = mflag and abs(b - c) < _BRENT_TOL
        cond5 = (not mflag) and abs(c - d) < _BRENT_TOL
        if cond1 or cond2 or cond3 or cond4 or cond5:
            s = 0.5 * (a + b)
            mflag = True
        else:
            mflag = False
        fs = _section(s, lam, r, chord, theta, af0, af1, waf, cl_tab, cd_tab, alpha0, dalpha, B, R, Rhub)[0]
        d = c
        c, fc = b, fb
        if fa * fs < 0.0:
            b, fb = s, fs
        else:
            a, fa = s, fs
        if abs(fa) < abs(fb):
            a, b, fa, fb = b, a, fb, fa
    return b


@njit
def _solve_phi(lam, r, chord, theta, af0, af1, waf, cl_tab, cd_tab, alpha0, dalpha, B, R, Rhub):
    """Inflow angle of one annulus: the first sign change of R scanning up from phi = 0+.

    Scans (0, pi/2] (propeller and windmill states with positive axial flow),
    then [-pi/2, 0) backwards (propeller-brake state). Returns (found, phi).
    """
    for quadrant in range(2):
        prev_phi = 0.0
        prev_f = 0.0
        for i in range(_N_SCAN + 1):
            t = i / _N_SCAN
            # quadratic spacing: dense near phi = 0, where hover roots of the outer annuli sit
            mag = _EPS_PHI + (0.5 * math.pi - _EPS_PHI) * t * t
            phi = mag if quadrant == 0 else -mag
            f = _section(
                phi, lam, r, chord, theta, af0, af1, waf, cl_tab, cd_tab, alpha0, dalpha, B, R, Rhub
            )[0]
            if f == 0.0:
                return True, phi
            if i > 0 and prev_f * f < 0.0:
                lo, hi, flo, fhi = prev_phi, phi, prev_f, f
                if lo > hi:
                    lo, hi, flo, fhi = hi, lo, fhi, flo
                root = _brent(
                    lo, hi, flo, fhi, lam, r, chord, theta, af0, af1, waf,
                    cl_tab, cd_tab, alpha0, dalpha, B, R, Rhub,
                )
                return True, root
            prev_phi = phi
            prev_f = f
    return False, 0.0


@njit
def bemt_forces_kernel(
    rpm, v_inf, r, dr, chord, theta, af0, af1, waf, cl_tab, cd_tab, alpha0, dalpha, B, R, Rhub, rho,
    thrust, torque, n_failed,
):
    """Raw (unclipped) BEMT thrust and torque for N operating points.

    Args:
        rpm, v_inf: operating points, shape (N,), rpm >= 0, v_inf >= 0 [m/s].
        r, dr, chord, theta: annulus centre radius, width [m], chord [m], pitch [rad], shape (M,).
        af0, af1, waf: the two airfoils blended at each annulus and the weight of af1, shape (M,).
        cl_tab, cd_tab: polars on a uniform grid, shape (n_airfoils, n_alpha); alpha0, dalpha [rad].
        B, R, Rhub, rho: blades, tip and hub radius [m], density [kg/m^3].
        thrust, torque: outputs [N], [N m], shape (N,), overwritten.
        n_failed: output, shape (N,): annuli without a bracketed root (contribute 0).
    """
    n_pts = rpm.shape[0]
    m = r.shape[0]
    for j in range(n_pts):
        omega = rpm[j] * (2.0 * math.pi / 60.0)
        T = 0.0
        Q = 0.0
        fails = 0
        if omega > 0.0:
            for i in range(m):
                vy = omega * r[i]
                lam = v_inf[j] / vy
                found, phi = _solve_phi(
                    lam, r[i], chord[i], theta[i], af0[i], af1[i], waf[i],
                    cl_tab, cd_tab, alpha0, dalpha, B, R, Rhub,
                )
                if not found:
                    fails += 1
                    continue
                _, cn, ct, inv_1pa, kp = _section(
                    phi, lam, r[i], chord[i], theta[i], af0[i], af1[i], waf[i],
                    cl_tab, cd_tab, alpha0, dalpha, B, R, Rhub,
                )
                s = math.sin(phi)
                c = math.cos(phi)
                # Relative speed from whichever momentum side is better conditioned.
                use_tangential = abs(c) >= abs(s) or v_inf[j] == 0.0
                w = vy / (c * (1.0 + kp)) if use_tangential else v_inf[j] / (s * inv_1pa)
                w2 = w * w
                if not math.isfinite(w2):
                    fails += 1
                    continue
                q_dyn = 0.5 * rho * w2 * chord[i] * dr[i] * B
                T += q_dyn * cn
                Q += q_dyn * ct * r[i]
        thrust[j] = T
        torque[j] = Q
        n_failed[j] = fails


def empty_outputs(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Output buffers for `bemt_forces_kernel`."""
    return np.empty(n), np.empty(n), np.empty(n, dtype=np.int64)
