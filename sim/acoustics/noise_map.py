"""Ground noise map and the paper's Table 7 acoustic indicators from a simulated trace.

For every control step of the trace, every ground cell whose centroid lies within the
culling radius of the vehicle's ground projection receives the propagated spectrum of the
four rotors (``propagation``: Eq. 15-16, ISO 9613-1 absorption at the band frequencies,
radiation angle measured from the body down axis); cells farther away receive nothing at
that step (paper Section 2.8). Per cell we keep the energy-averaged level over the WHOLE
mission (L_eq: culled steps count as silence) and the maximum; both unweighted and
A-weighted. Cells never within the radius have NaN levels (and ``heard_steps == 0``).

Indicators (paper Table 7, arithmetic means over time):
- ``mean_spl_db`` / ``mean_spl_dba``: per step, the arithmetic mean over the receivers inside
  the radius of their broadband SPL [dB] / [dBA]; then the mean over the steps that had any.
- ``mean_swl_db``: mean over all steps of the vehicle's source SWL [dB] as the simulator
  computes it (``inloop``: 4 rotors at the tilt angle, power-summed).

Speed: the spectrum enters only through two small precomputed tables over (zeta, d) of
the band-summed received energy including absorption (unweighted and A-weighted), because
the per-rotor emission is separable, L(zeta, rpm, f) = S(zeta, f) + G(rpm) (``inloop``).
The per-step, per-cell work is then two bilinear lookups (numba).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from sim._blas import one_thread_blas
from sim._jit import njit
from sim.acoustics.absorption import absorption_db_per_m
from sim.acoustics.bands import band_a_weighting_db
from sim.acoustics.inloop import SwlTable, default_swl_table
from sim.acoustics.propagation import (
    MIN_DISTANCE_M,
    band_spl_db,
    body_down_axis,
    broadband_db,
    directivity_index_db,
    ground_grid,
)
from sim.interp import bilinear_at

D_STEP_M = 0.25
"""Distance step of the (zeta, d) energy tables [m] (absorption changes < 0.04 dB per step)."""


@dataclass(frozen=True)
class NoiseMap:
    """A mission's ground noise map.

    Attributes:
        x_m, y_m: (N,) cell-centroid coordinates [m]; maps are indexed [ix, iy].
        leq_db, leq_dba: (N, N) energy-mean SPL over the whole mission [dB], [dBA] (NaN: never heard).
        lmax_db, lmax_dba: (N, N) maximum SPL over the mission [dB], [dBA] (NaN: never heard).
        heard_steps: (N, N) number of steps the cell was inside the culling radius.
        mean_spl_db, mean_spl_dba: Table 7 "avg SPL at receivers" [dB], [dBA] (NaN if none).
        mean_swl_db: Table 7 "avg source SWL" [dB].
        n_steps: steps in the trace. duration_s: mission time [s].
        step_spl_db, step_spl_dba: (n_steps,) mean SPL over the cells heard at each step [dB], [dBA]
            (NaN when none): Figure 11's "averaged SPL at receivers" against time.
    """

    x_m: np.ndarray
    y_m: np.ndarray
    leq_db: np.ndarray
    leq_dba: np.ndarray
    lmax_db: np.ndarray
    lmax_dba: np.ndarray
    heard_steps: np.ndarray
    mean_spl_db: float
    mean_spl_dba: float
    mean_swl_db: float
    n_steps: int
    duration_s: float
    step_spl_db: np.ndarray
    step_spl_dba: np.ndarray


def received_energy_tables(table: SwlTable, d_max_m: float, temp_c: float, rel_humidity_pct: float,
                           pressure_kpa: float, directivity: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Band-summed received energy of ONE rotor at ``reference_rpm``, before spreading.

    E[iz, id] = sum_f 10^((S(zeta_iz, f) - alpha_f d_id) / 10) on the table's zeta grid and
    d_id = id * D_STEP_M; the A-weighted table adds A(f). With ``directivity`` the source is
    written as its sphere-averaged level plus DI(f, zeta) (Eq. D.6-D.8); the data's L_w(zeta)
    already carries the directivity, so both forms give the same numbers (no double counting).

    Returns:
        ``(e_z, e_a)``, each (n_zeta, n_d) [linear, re 1 pW].
    """
    alpha = absorption_db_per_m(table.freqs_hz, temp_c, rel_humidity_pct, pressure_kpa)
    spec = table.spectrum_ref_db
    if directivity:
        l_mean, di = directivity_index_db(spec, table.zeta)
        spec = l_mean[None, :] + di
    d = np.arange(0.0, d_max_m + 2.0 * D_STEP_M, D_STEP_M)
    att = 10.0 ** (-(alpha[None, :] * d[:, None]) / 10.0)  # (n_d, 63)
    src = 10.0 ** (spec / 10.0)  # (n_zeta, 63)
    a_w = 10.0 ** (band_a_weighting_db() / 10.0)
    with one_thread_blas():  # the same bits in a 1-thread worker and a 2-thread API process
        return src @ att.T, (src * a_w) @ att.T


@njit
def _map_kernel(pos: np.ndarray, down: np.ndarray, gain: np.ndarray, gx: np.ndarray, gy: np.ndarray,
                cell: float,
                radius: float, e_z: np.ndarray, e_a: np.ndarray, zeta_step: float, d_step: float,
                sum_z: np.ndarray, sum_a: np.ndarray, max_z: np.ndarray, max_a: np.ndarray,
                heard: np.ndarray, step_mean: np.ndarray) -> None:
    """Accumulate energies per cell; ``step_mean[k] = (mean dB, mean dBA, n receivers)``."""
    n = pos.shape[0]
    n_cells = gx.shape[0]
    x0 = gx[0] - 0.5 * cell
    y0 = gy[0] - 0.5 * cell
    r2 = radius * radius
    four_pi = 4.0 * math.pi
    # the tables are blended along d first (their axis 1), hence the transposes (sim.interp, Notes)
    e_z_by_d = e_z.T
    e_a_by_d = e_a.T
    for k in range(n):
        sx, sy, sz = pos[k, 0], pos[k, 1], pos[k, 2]
        ax, ay, az = down[k, 0], down[k, 1], down[k, 2]
        i_lo = max(0, int((sx - radius - x0) // cell))
        i_hi = min(n_cells - 1, int((sx + radius - x0) // cell))
        j_lo = max(0, int((sy - radius - y0) // cell))
        j_hi = min(n_cells - 1, int((sy + radius - y0) // cell))
        acc_z = 0.0
        acc_a = 0.0
        cnt = 0
        for i in range(i_lo, i_hi + 1):
            dx = gx[i] - sx
            for j in range(j_lo, j_hi + 1):
                dy = gy[j] - sy
                h2 = dx * dx + dy * dy
                if h2 > r2:
                    continue
                dz = -sz
                d = math.sqrt(h2 + dz * dz)
                # Directly below a grounded vehicle the direction is undefined: take zeta = 0.
                c = 1.0 if d < 1e-12 else (ax * dx + ay * dy + az * dz) / d
                c = min(1.0, max(-1.0, c))
                d = max(d, MIN_DISTANCE_M)
                fz = math.acos(c) / zeta_step
                fd = d / d_step
                scale = gain[k] / (four_pi * d * d)
                ez = scale * bilinear_at(e_z_by_d, fd, fz)
                ea = scale * bilinear_at(e_a_by_d, fd, fz)
                sum_z[i, j] += ez
                sum_a[i, j] += ea
                if ez > max_z[i, j]:
                    max_z[i, j] = ez
                if ea > max_a[i, j]:
                    max_a[i, j] = ea
                heard[i, j] += 1
                acc_z += 10.0 * math.log10(ez)
                acc_a += 10.0 * math.log10(ea)
                cnt += 1
        if cnt > 0:
            step_mean[k, 0] = acc_z / cnt
            step_mean[k, 1] = acc_a / cnt
        step_mean[k, 2] = cnt


def _setting(settings: Any, name: str) -> float:
    try:
        return getattr(settings, name)
    except AttributeError:
        raise TypeError(f"settings must be a sim.params.NoiseSettings (missing {name!r})") from None


def ground_noise_map(trace: Any, settings: Any, table: SwlTable | None = None,
                     origin_m: tuple[float, float] = (0.0, 0.0)) -> NoiseMap:
    """Ground noise map and Table 7 indicators of one simulated mission.

    Args:
        trace: a ``sim.engine.Trace`` (uses ``t``, ``position``, ``euler``, ``rpm``).
        settings: a ``sim.params.NoiseSettings`` (cell_size_m, grid_size_m, culling_radius_m,
            temperature_c, relative_humidity_pct, pressure_kpa, directivity).
        table: emission table (default: ``default_swl_table()``).
        origin_m: lower-left corner of the grid [m]; the missions live in [0, 100] m.

    Returns:
        The ``NoiseMap``.

    Raises:
        ValueError: for a bad grid (size not a positive multiple of the cell) or trace arrays.
        TypeError: if ``settings`` lacks a NoiseSettings field.
    """
    tab = default_swl_table() if table is None else table
    cell = float(_setting(settings, "cell_size_m"))
    size = float(_setting(settings, "grid_size_m"))
    radius = float(_setting(settings, "culling_radius_m"))
    if not (cell > 0.0 and size > 0.0 and radius >= 0.0):
        raise ValueError("cell_size_m and grid_size_m must be > 0 and culling_radius_m >= 0")
    n_cells = round(size / cell)
    if n_cells < 1 or abs(n_cells * cell - size) > 1e-6 * size:
        raise ValueError(f"grid_size_m={size} must be a whole multiple of cell_size_m={cell}")
    pos = np.ascontiguousarray(trace.position, dtype=np.float64)
    euler = np.asarray(trace.euler, dtype=np.float64)
    rpm = np.asarray(trace.rpm, dtype=np.float64)
    n = pos.shape[0]
    if pos.shape != (n, 3) or euler.shape != (n, 3) or rpm.shape != (n, 4) or n == 0:
        raise ValueError("trace needs position[n,3], euler[n,3], rpm[n,4] with n >= 1")
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(euler)) and np.all(np.isfinite(rpm))):
        raise ValueError("trace arrays must be finite")
    gx = ground_grid(n_cells, cell, (origin_m[0], 0.0))
    gy = ground_grid(n_cells, cell, (origin_m[1], 0.0))
    down = np.ascontiguousarray(body_down_axis(euler))
    # Power sum over the 4 rotors of the RPM law (same interpolation as the table's rows).
    gain_db = np.interp(np.clip(rpm, 0.0, tab.rpm[-1]), tab.rpm, tab.rpm_gain_db)
    gain = np.sum(10.0 ** (gain_db / 10.0), axis=1)
    d_max = math.sqrt(float(np.max(np.abs(pos[:, 2]))) ** 2 + (radius + cell) ** 2) + MIN_DISTANCE_M
    e_z, e_a = received_energy_tables(tab, d_max, float(_setting(settings, "temperature_c")),
                                      float(_setting(settings, "relative_humidity_pct")),
                                      float(_setting(settings, "pressure_kpa")),
                                      bool(_setting(settings, "directivity")))
    shape = (n_cells, n_cells)
    sum_z, sum_a = np.zeros(shape), np.zeros(shape)
    max_z, max_a = np.zeros(shape), np.zeros(shape)
    heard = np.zeros(shape, dtype=np.int64)
    step_mean = np.zeros((n, 3))
    _map_kernel(pos, down, gain, gx, gy, cell, radius, e_z, e_a, tab.zeta_step, D_STEP_M,
                sum_z, sum_a, max_z, max_a, heard, step_mean)
    seen = heard > 0
    with np.errstate(divide="ignore"):
        def level(e: np.ndarray) -> np.ndarray:
            return np.where(seen, 10.0 * np.log10(np.where(seen, e, 1.0)), np.nan)

        leq_db, leq_dba = level(sum_z / n), level(sum_a / n)
        lmax_db, lmax_dba = level(max_z), level(max_a)
    active = step_mean[:, 2] > 0
    tilt = np.arccos(np.clip(down[:, 2] * -1.0, -1.0, 1.0))
    swl = tab.source_swl_db(tilt, rpm)
    t = np.asarray(trace.t, dtype=np.float64)
    return NoiseMap(
        x_m=gx, y_m=gy, leq_db=leq_db, leq_dba=leq_dba, lmax_db=lmax_db, lmax_dba=lmax_dba,
        heard_steps=heard,
        mean_spl_db=float(np.mean(step_mean[active, 0])) if active.any() else math.nan,
        mean_spl_dba=float(np.mean(step_mean[active, 1])) if active.any() else math.nan,
        mean_swl_db=float(np.mean(swl)), n_steps=int(n),
        duration_s=float(t[-1] - t[0] + (t[1] - t[0] if n > 1 else 0.0)),
        step_spl_db=np.where(active, step_mean[:, 0], np.nan),
        step_spl_dba=np.where(active, step_mean[:, 1], np.nan),
    )


@dataclass(frozen=True)
class ReceiverSpectra:
    """Received spectra at one control step, for the receivers inside the culling radius.

    Attributes:
        xy_m: (m, 2) receiver (cell-centroid) coordinates [m].
        band_db: (m, 63) SPL per band [dB] (Eq. 16).
        broadband_db, broadband_dba: (m,) broadband SPL [dB], A-weighted [dBA].
    """

    xy_m: np.ndarray
    band_db: np.ndarray
    broadband_db: np.ndarray
    broadband_dba: np.ndarray


def receiver_spectra(trace: Any, step: int, settings: Any, table: SwlTable | None = None,
                     origin_m: tuple[float, float] = (0.0, 0.0)) -> ReceiverSpectra:
    """Per-band SPL at the receivers heard at one step (the spectral path behind the map).

    Same geometry and model as :func:`ground_noise_map`, evaluated band by band with numpy
    (per-rotor spectrum interpolated in zeta, RPM law per rotor, power sum over rotors).

    Raises:
        IndexError: if ``step`` is outside the trace.
    """
    tab = default_swl_table() if table is None else table
    cell = float(_setting(settings, "cell_size_m"))
    n_cells = round(float(_setting(settings, "grid_size_m")) / cell)
    radius = float(_setting(settings, "culling_radius_m"))
    pos = np.asarray(trace.position, dtype=np.float64)
    if not -pos.shape[0] <= step < pos.shape[0]:
        raise IndexError(f"step={step} is outside the trace ({pos.shape[0]} steps)")
    src = pos[step]
    gx = ground_grid(n_cells, cell, (origin_m[0], 0.0))
    gy = ground_grid(n_cells, cell, (origin_m[1], 0.0))
    xx, yy = np.meshgrid(gx, gy, indexing="ij")
    keep = (xx - src[0]) ** 2 + (yy - src[1]) ** 2 <= radius**2
    rec = np.column_stack([xx[keep], yy[keep], np.zeros(int(keep.sum()))])
    down = body_down_axis(np.asarray(trace.euler, dtype=np.float64)[step])
    v = rec - src
    d = np.maximum(np.linalg.norm(v, axis=1), MIN_DISTANCE_M)
    with np.errstate(invalid="ignore", divide="ignore"), one_thread_blas():
        c = np.where(np.linalg.norm(v, axis=1) > 1e-12, v @ down / np.linalg.norm(v, axis=1), 1.0)
    zeta = np.arccos(np.clip(c, -1.0, 1.0))
    spec = np.stack([np.interp(zeta, tab.zeta, tab.spectrum_ref_db[:, k]) for k in range(tab.freqs_hz.size)],
                    axis=1)
    rpm = np.clip(np.asarray(trace.rpm, dtype=np.float64)[step], 0.0, tab.rpm[-1])
    gain_db = 10.0 * np.log10(np.sum(10.0 ** (np.interp(rpm, tab.rpm, tab.rpm_gain_db) / 10.0)))
    alpha = absorption_db_per_m(tab.freqs_hz, float(_setting(settings, "temperature_c")),
                                float(_setting(settings, "relative_humidity_pct")),
                                float(_setting(settings, "pressure_kpa")))
    band = band_spl_db(spec + gain_db, d, alpha)
    return ReceiverSpectra(xy_m=rec[:, :2], band_db=band, broadband_db=broadband_db(band),
                           broadband_dba=broadband_db(band, a_weighted=True))
