"""Free-field propagation of band levels to ground receivers (paper Eq. 15-16, Appendix D).

    L_p(f) = L_w(f) - A_sp(d) - alpha(f) d + DI(f, theta)        (Eq. 16 / D.8)
    A_sp(d) = 10 log10(4 pi d^2)                                  (Eq. 15)

alpha from ISO 9613-1 at the bands' real 1/12-octave centre frequencies (``absorption``).
Receivers sit at the centroids of an N x N ground grid (z = 0); only those within a radius
of the vehicle's ground projection are evaluated (paper Section 2.8, radius culling).
The four rotors are treated as one point source at the vehicle centre (they are 0.32 m
from it; receivers are metres away).
"""

from __future__ import annotations

import math

import numpy as np

from sim.acoustics.bands import N_BANDS, band_a_weighting_db, power_sum_db

MIN_DISTANCE_M = 1.0
"""Source-receiver distances below this are evaluated at it: Eq. 15 is a far-field law and
diverges at d = 0 (the vehicle is about 1 m across); used by the noise map."""


def spreading_db(distance_m: np.ndarray | float) -> np.ndarray:
    """Spherical spreading A_sp = 10 log10(4 pi d^2) [dB] (Eq. 15).

    Raises:
        ValueError: if a distance is not finite and > 0.
    """
    d = np.asarray(distance_m, dtype=np.float64)
    if not np.all(np.isfinite(d)) or np.any(d <= 0.0):
        raise ValueError("distance_m must be finite and > 0 (negative or zero distance)")
    return 10.0 * np.log10(4.0 * math.pi * d * d)


def band_spl_db(lw_db: np.ndarray, distance_m: np.ndarray | float, alpha_db_per_m: np.ndarray,
                di_db: np.ndarray | None = None) -> np.ndarray:
    """Received band SPL [dB] (Eq. 16).

    Args:
        lw_db: source band sound power levels [dB], (..., 63).
        distance_m: source-receiver distance [m], (...) broadcastable, > 0.
        alpha_db_per_m: absorption per band [dB/m], (63,).
        di_db: optional directivity index [dB], (..., 63).

    Returns:
        L_p per band [dB], (..., 63).

    Raises:
        ValueError: if shapes do not end in 63 bands or a distance is not > 0.
    """
    lw = np.asarray(lw_db, dtype=np.float64)
    alpha = np.asarray(alpha_db_per_m, dtype=np.float64)
    if lw.shape[-1:] != (N_BANDS,) or alpha.shape != (N_BANDS,):
        raise ValueError(f"lw_db must end in {N_BANDS} bands and alpha_db_per_m have shape ({N_BANDS},)")
    d = np.asarray(distance_m, dtype=np.float64)[..., None]
    out = lw - spreading_db(d) - alpha * d
    if di_db is not None:
        out = out + np.asarray(di_db, dtype=np.float64)
    return out


def broadband_db(band_db: np.ndarray, a_weighted: bool = False) -> np.ndarray:
    """Broadband level [dB or dBA] of band levels (..., 63): energetic sum, optionally A-weighted."""
    b = np.asarray(band_db, dtype=np.float64)
    if b.shape[-1:] != (N_BANDS,):
        raise ValueError(f"band_db must end in {N_BANDS} bands, got {b.shape}")
    return power_sum_db(b + band_a_weighting_db() if a_weighted else b, axis=-1)


def directivity_index_db(level_db: np.ndarray, zeta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split an angle-dependent band level into a sphere average and a directivity index.

    DI(f, zeta) = 10 log10(I(f, zeta) / I_bar(f)), I_bar = (1/4pi) int I sin(zeta) dzeta dphi
    (Eq. D.6-D.7, axisymmetric about the rotor axis; trapezoidal rule on the given grid).

    Args:
        level_db: (n_zeta, 63) band levels over the polar grid [dB].
        zeta: (n_zeta,) polar angles covering [0, pi] [rad].

    Returns:
        ``(l_mean_db (63,), di_db (n_zeta, 63))`` with ``l_mean_db + di_db == level_db``.
    """
    z = np.asarray(zeta, dtype=np.float64)
    lev = np.asarray(level_db, dtype=np.float64)
    if z.ndim != 1 or lev.shape != (z.size, N_BANDS) or abs(z[0]) > 1e-12 or abs(z[-1] - math.pi) > 1e-9:
        raise ValueError("zeta must span [0, pi] and level_db have shape (len(zeta), 63)")
    intensity = 10.0 ** (lev / 10.0)
    wts = np.sin(z)[:, None]
    mean = np.trapezoid(intensity * wts, z, axis=0) / 2.0  # (1/4pi) * 2pi * int(... sin)
    l_mean = 10.0 * np.log10(mean)
    return l_mean, lev - l_mean


def ground_grid(n_cells: int, cell_size_m: float, origin_m: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """Cell-centroid coordinates of an N x N ground grid, (N,) per axis, starting at ``origin_m``."""
    if n_cells < 1:
        raise ValueError("n_cells must be >= 1")
    if not cell_size_m > 0.0:
        raise ValueError("cell_size_m must be > 0")
    return origin_m[0] + (np.arange(n_cells) + 0.5) * cell_size_m


def body_down_axis(euler: np.ndarray) -> np.ndarray:
    """World direction of the body -z axis (rotor axis, pointing down), (n, 3), from (roll, pitch, yaw).

    Body-to-world R = Rz(yaw) Ry(pitch) Rx(roll) (physics.md); the result is -R[:, 2].
    """
    e = np.asarray(euler, dtype=np.float64)
    r, p, y = e[..., 0], e[..., 1], e[..., 2]
    bz = np.stack([np.cos(r) * np.sin(p) * np.cos(y) + np.sin(r) * np.sin(y),
                   np.cos(r) * np.sin(p) * np.sin(y) - np.sin(r) * np.cos(y),
                   np.cos(r) * np.cos(p)], axis=-1)
    return -bz


def radiation_angle(down_axis: np.ndarray, source_m: np.ndarray, receiver_m: np.ndarray) -> np.ndarray:
    """Angle [rad] between the body down axis and the source-to-receiver direction (the data's zeta).

    Args:
        down_axis: (..., 3) unit vectors; source_m: (..., 3); receiver_m: (..., 3).
    """
    v = np.asarray(receiver_m, float) - np.asarray(source_m, float)
    d = np.linalg.norm(v, axis=-1)
    if np.any(d <= 0.0):
        raise ValueError("receiver coincides with the source (zero distance)")
    c = np.sum(np.asarray(down_axis, float) * v, axis=-1) / d
    return np.arccos(np.clip(c, -1.0, 1.0))
