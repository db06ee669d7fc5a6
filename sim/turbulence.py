"""Dryden turbulence, MIL-F-8785C low-altitude form, discretized exactly (paper Appendix B).

Intensities and scales (h in feet, W20 the wind at 20 ft):
    sigma_w = 0.1 W20,  sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4,
    L_w = h,  L_u = L_v = h / (0.177 + 0.000823 h)^1.2.
Shaping filters (tau = L / V, V the speed that converts space into time):
    H_u(s) ~ 1 / (1 + tau_u s),   H_v,w(s) ~ (1 + sqrt(3) tau s) / (1 + tau s)^2,
whose one-sided PSDs are the standard Dryden forms
    Phi_u = sigma^2 (2L/pi) / (1 + (L W)^2),
    Phi_v,w = sigma^2 (L/pi) (1 + 3 (L W)^2) / (1 + (L W)^2)^2     (W spatial frequency),
each integrating to sigma^2.

Notes:
    The paper prints B.2 and B.3 with ``1 + 4 L^2 W^2 / (1 + L^2 W^2)`` and ``1 + 3 ...``,
    which integrate to 1.5 sigma^2 and 1.25 sigma^2, i.e. contradict sigma being the
    standard deviation; we implement the standard MIL-F-8785C shapes (``1 + 2 L^2 W^2 /
    (1 + L^2 W^2)`` written that way) and test against them.

Realisation: each filter is a linear SDE in normalized coordinates (stationary
covariance independent of tau, so tau may change every step with altitude and
speed), advanced with its exact transition matrix Phi = exp(A dt) and exact
process-noise covariance Qd = P - Phi P Phi^T, driven by standard normal draws
``n[5]`` per step in real time (no time stretching). The gusts are world-frame
(paper Section 2.1: x, y, z of the inertial frame).
"""

from __future__ import annotations

import math

import numpy as np

from sim._jit import njit
from sim._layout import TS_U, TS_V1, TS_V2, TS_W1, TS_W2

FOOT_M = 0.3048
KNOT_M_S = 0.514444
SQRT3 = math.sqrt(3.0)


@njit
def dryden_scales(altitude_m: float, w20_m_s: float, min_alt_ft: float) -> tuple[float, float, float, float]:
    """``(sigma_uv [m/s], sigma_w [m/s], L_uv [m], L_w [m])`` at an altitude (MIL-F-8785C low altitude)."""
    h = altitude_m / FOOT_M
    if not h >= min_alt_ft:  # also catches NaN
        h = min_alt_ft
    if h > 1000.0:
        h = 1000.0
    base = 0.177 + 0.000823 * h
    sigma_w = 0.1 * w20_m_s
    sigma_u = sigma_w / base**0.4
    l_u = h / base**1.2 * FOOT_M
    l_w = h * FOOT_M
    return sigma_u, sigma_w, l_u, l_w


@njit
def dryden_init(ts: np.ndarray, n: np.ndarray) -> None:
    """Draw the filter state from its stationary distribution using the draws ``n[5]``."""
    ts[TS_U] = n[0]
    # stationary covariance [[1, 1/2], [1/2, 1/2]]: Cholesky [[1, 0], [1/2, 1/2]]
    ts[TS_V1] = n[1]
    ts[TS_V2] = 0.5 * n[1] + 0.5 * n[2]
    ts[TS_W1] = n[3]
    ts[TS_W2] = 0.5 * n[3] + 0.5 * n[4]


@njit
def _second_order_step(ts: np.ndarray, i1: int, i2: int, a: float, dt: float, n1: float, n2: float) -> None:
    """Exact step of x1' = -a x1 + sqrt(2a) w, x2' = a (x1 - x2) (stationary cov [[1, .5], [.5, .5]])."""
    ah = a * dt
    e = math.exp(-ah)
    e2 = e * e
    x1 = ts[i1]
    x2 = ts[i2]
    # Phi = e [[1, 0], [ah, 1]]; Qd = P - Phi P Phi^T
    q11 = 1.0 - e2
    q12 = 0.5 - e2 * (ah + 0.5)
    q22 = 0.5 - e2 * (ah * ah + ah + 0.5)
    l11 = math.sqrt(q11) if q11 > 0.0 else 0.0
    l21 = q12 / l11 if l11 > 0.0 else 0.0
    r = q22 - l21 * l21
    l22 = math.sqrt(r) if r > 0.0 else 0.0
    ts[i1] = e * x1 + l11 * n1
    ts[i2] = e * (ah * x1 + x2) + l21 * n1 + l22 * n2


@njit
def dryden_step(ts: np.ndarray, n: np.ndarray, altitude_m: float, airspeed_m_s: float, w20_m_s: float,
                min_alt_ft: float, dt: float, wind: np.ndarray) -> None:
    """Advance the three filters by ``dt`` with draws ``n[5]``; write the gust ``wind[3]`` [m/s]."""
    sigma_u, sigma_w, l_u, l_w = dryden_scales(altitude_m, w20_m_s, min_alt_ft)
    a_u = airspeed_m_s / l_u
    a_w = airspeed_m_s / l_w
    e = math.exp(-a_u * dt)
    ts[TS_U] = e * ts[TS_U] + math.sqrt(max(1.0 - e * e, 0.0)) * n[0]
    _second_order_step(ts, TS_V1, TS_V2, a_u, dt, n[1], n[2])
    _second_order_step(ts, TS_W1, TS_W2, a_w, dt, n[3], n[4])
    dryden_output(ts, sigma_u, sigma_w, wind)


@njit
def dryden_output(ts: np.ndarray, sigma_u: float, sigma_w: float, wind: np.ndarray) -> None:
    """Gust components from the normalized filter state."""
    c = 1.0 / math.sqrt(2.0)
    wind[0] = sigma_u * ts[TS_U]
    wind[1] = sigma_u * c * (SQRT3 * ts[TS_V1] + (1.0 - SQRT3) * ts[TS_V2])
    wind[2] = sigma_w * c * (SQRT3 * ts[TS_W1] + (1.0 - SQRT3) * ts[TS_W2])


def noise_draws(seed: int, n_steps: int) -> np.ndarray:
    """Standard normal draws ``[n_steps + 1, 5]`` for one realisation (row 0 initializes).

    PCG64 seeded with ``seed``: the same seed gives the same gusts in any process.
    """
    return np.random.Generator(np.random.PCG64(int(seed))).standard_normal((n_steps + 1, 5))


def dryden_series(n_steps: int, dt: float, altitude_m: float, airspeed_m_s: float, w20_knots: float = 15.0,
                  seed: int = 0, min_alt_ft: float = 10.0) -> np.ndarray:
    """A gust series ``[n_steps, 3]`` (u, v, w) [m/s] at fixed altitude and speed (for tests and plots)."""
    n = noise_draws(seed, n_steps)
    out = np.empty((n_steps, 3))
    _series(n, dt, altitude_m, airspeed_m_s, w20_knots * KNOT_M_S, min_alt_ft, out)
    return out


@njit
def _series(n: np.ndarray, dt: float, h: float, v: float, w20: float, min_alt_ft: float,
            out: np.ndarray) -> None:
    ts = np.zeros(5)
    dryden_init(ts, n[0])
    wind = np.zeros(3)
    for k in range(out.shape[0]):
        dryden_step(ts, n[k + 1], h, v, w20, min_alt_ft, dt, wind)
        out[k, 0] = wind[0]
        out[k, 1] = wind[1]
        out[k, 2] = wind[2]


def dryden_psd(freq_hz: np.ndarray, altitude_m: float, airspeed_m_s: float, w20_knots: float = 15.0,
               min_alt_ft: float = 10.0) -> np.ndarray:
    """Theoretical one-sided temporal PSDs ``[len(freq), 3]`` [(m/s)^2/Hz] of u, v, w (B.1-B.3, standard)."""
    su, sw, lu, lw = dryden_scales(altitude_m, w20_knots * KNOT_M_S, min_alt_ft)
    om = 2.0 * np.pi * np.asarray(freq_hz, dtype=float) / airspeed_m_s  # spatial frequency [rad/m]
    jac = 2.0 * np.pi / airspeed_m_s  # d(Omega)/d(f)
    xu = (lu * om) ** 2
    xw = (lw * om) ** 2
    phi_u = su**2 * (2.0 * lu / np.pi) / (1.0 + xu)
    phi_v = su**2 * (lu / np.pi) * (1.0 + 3.0 * xu) / (1.0 + xu) ** 2
    phi_w = sw**2 * (lw / np.pi) * (1.0 + 3.0 * xw) / (1.0 + xw) ** 2
    return np.stack([phi_u, phi_v, phi_w], axis=1) * jac
