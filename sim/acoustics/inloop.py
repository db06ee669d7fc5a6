"""The in-loop emission path: per-rotor SWL tables over (zeta, RPM) from the trained DNN.

Construction (paper Section 2.3 "combined with a lookup table of angle-dependent
corrections"; physics.md, Acoustics):

1. The shipped DNN is evaluated at the data's own reference condition, the hover mean
   rotor speeds (2900.3, 2646.4, 2531.7, 2799.7) RPM, whose mean ``anchor_rpm`` = 2719.5 RPM,
   on the angle grid: whole-drone band levels L_w(zeta, f).
2. One rotor: L_w - 10 log10(4), at ``anchor_rpm``.
3. Moved to the nominal reference ``reference_rpm`` = 2500 RPM with the RPM law
   (``emission.rpm_law_db``): + 50 log10(2500 / 2719.5) = -1.83 dB. This is the step the
   companion code skipped (it built the table at 2720 RPM and used it as the 2500 RPM one).
4. ``level(zeta, rpm, f) = spectrum_ref_db(zeta, f) + rpm_gain_db(rpm)``, with
   ``rpm_gain_db = rpm_law_db(rpm, 2500)`` (floored below 250 RPM, so finite at 0 RPM).

Angles: the data cover zeta in [0, pi/2] (straight down to horizontal). Above the rotor
plane (zeta > pi/2) the table mirrors the level below it, L(zeta) = L(pi - zeta): rotor
loading noise radiates as a dipole along the rotor axis, symmetric about the disc plane.
This is an assumption (no measurement above the drone); the ground never sees it in level
flight.

The RPM dependence is a pure level shift, so the tables are separable: the noise map uses
``spectrum_ref_db`` and ``rpm_gain_db`` directly (identical to the band table).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cache

import numpy as np

from sim._jit import njit
from sim.acoustics.bands import band_frequencies, power_sum_db
from sim.acoustics.data import load_emission_data
from sim.acoustics.emission import (
    REFERENCE_RPM,
    ROTORS_PER_DRONE,
    RPM_FLOOR,
    RPM_LAW_EXPONENT,
    DnnEmission,
    load_dnn,
    rpm_law_db,
)
from sim.interp import bilinear

ZETA_STEP = math.pi / 180.0
"""Angle step of the broadband table [rad] (1 degree; 181 points over [0, pi])."""
RPM_STEP = 10.0
"""RPM step of the broadband table (301 points over [0, 3000])."""
RPM_MAX = 3000.0
"""Upper end of the RPM grid (paper Table E.8: max rotor speed)."""
BAND_ZETA_STEP = math.pi / 90.0
"""Angle step of the 63-band table [rad] (2 degrees: keeps it at 5.5 MB)."""
BAND_RPM_STEP = 25.0
"""RPM step of the 63-band table."""
LN10_OVER_10 = math.log(10.0) / 10.0


@dataclass(frozen=True)
class BandTable:
    """Per-rotor band levels on uniform grids from 0.

    Attributes:
        zeta: (n_zeta,) angle from the downward vertical [rad], 0..pi, step ``zeta_step``.
        rpm: (n_rpm,) rotor speed grid [RPM], 0..3000, step ``rpm_step``.
        level_db: (n_zeta, n_rpm, 63) band sound power level of one rotor [dB].
        freqs_hz: (63,) band centre frequencies [Hz].
    """

    zeta: np.ndarray
    rpm: np.ndarray
    level_db: np.ndarray
    freqs_hz: np.ndarray
    zeta_step: float
    rpm_step: float


@dataclass(frozen=True)
class SwlTable:
    """Broadband per-rotor SWL over (zeta, RPM), plus its separable band parts.

    Attributes:
        zeta: (n_zeta,) uniform angle grid over [0, pi] [rad], step ``zeta_step``.
        rpm: (n_rpm,) uniform speed grid over [0, 3000] [RPM], step ``rpm_step``.
        level_db: (n_zeta, n_rpm) broadband (63-band power sum) SWL of ONE rotor [dB], finite.
        zeta_step, rpm_step: grid steps, so a kernel can index ``level_db`` directly.
        spectrum_ref_db: (n_zeta, 63) one rotor's band levels at ``reference_rpm`` [dB].
        rpm_gain_db: (n_rpm,) level change relative to ``reference_rpm`` [dB] (the RPM law).
        reference_rpm: nominal reference speed of ``spectrum_ref_db`` (2500 RPM).
        anchor_rpm: mean rotor speed at which the DNN was evaluated (data hover reference).
        rpm_law_exponent, rpm_floor: the RPM law (``emission.rpm_law_db``).
        freqs_hz: (63,) band centre frequencies [Hz].
    """

    zeta: np.ndarray
    rpm: np.ndarray
    level_db: np.ndarray
    zeta_step: float
    rpm_step: float
    spectrum_ref_db: np.ndarray
    rpm_gain_db: np.ndarray
    reference_rpm: float
    anchor_rpm: float
    rpm_law_exponent: float
    rpm_floor: float
    freqs_hz: np.ndarray
    _band: list = field(default_factory=list, repr=False, compare=False)

    @property
    def zeta_level_db(self) -> np.ndarray:
        """(n_zeta,) broadband SWL of one rotor at ``reference_rpm`` [dB] (separable part in zeta)."""
        return power_sum_db(self.spectrum_ref_db, axis=-1)

    @property
    def band_table(self) -> BandTable:
        """The (n_zeta, n_rpm, 63) per-rotor band table (2 deg x 25 RPM; built on first use)."""
        if not self._band:
            zeta = np.linspace(0.0, math.pi, round(math.pi / BAND_ZETA_STEP) + 1)
            rpm = np.linspace(0.0, RPM_MAX, round(RPM_MAX / BAND_RPM_STEP) + 1)
            spec = np.stack([np.interp(zeta, self.zeta, self.spectrum_ref_db[:, k])
                             for k in range(self.spectrum_ref_db.shape[1])], axis=1)
            gain = rpm_law_db(rpm, self.reference_rpm, self.rpm_law_exponent, self.rpm_floor)
            level = spec[:, None, :] + gain[None, :, None]
            self._band.append(BandTable(zeta, rpm, level, self.freqs_hz, BAND_ZETA_STEP, BAND_RPM_STEP))
        return self._band[0]

    def lookup_db(self, zeta: np.ndarray | float, rpm: np.ndarray | float) -> np.ndarray:
        """Bilinear broadband SWL of one rotor [dB] (numpy, broadcasting; clamped to the grid).

        Raises:
            ValueError: if an input is not finite.
        """
        z, w = np.broadcast_arrays(np.asarray(zeta, float), np.asarray(rpm, float))
        if not (np.all(np.isfinite(z)) and np.all(np.isfinite(w))):
            raise ValueError("zeta and rpm must be finite")
        out = np.empty(z.shape)
        _bilinear_many(self.level_db, self.zeta_step, self.rpm_step, z.ravel(), w.ravel(), out.reshape(-1))
        return out

    def source_swl_db(self, zeta: np.ndarray | float, rpm: np.ndarray) -> np.ndarray:
        """Vehicle SWL [dB]: per-rotor lookups at (zeta, rpm_i), power-summed over the 4 rotors.

        Args:
            zeta: (...) angle [rad] (contracts: the tilt of the body -z axis from the vertical).
            rpm: (..., 4) rotor speeds [RPM].
        """
        w = np.asarray(rpm, float)
        if w.ndim == 0 or w.shape[-1] != 4:
            raise ValueError(f"rpm must have shape (..., 4), got {w.shape}")
        per_rotor = self.lookup_db(np.asarray(zeta, float)[..., None], w)
        return power_sum_db(per_rotor, axis=-1)


@njit
def swl_bilinear(level_db: np.ndarray, zeta_step: float, rpm_step: float, zeta: float, rpm: float) -> float:
    """Bilinear value of ``level_db[n_zeta, n_rpm]`` at (zeta, rpm), clamped to the grid edges."""
    # blended along RPM first (the table's axis 1), hence the transpose (sim.interp, Notes)
    return bilinear(level_db.T, rpm, rpm_step, zeta, zeta_step)


@njit
def source_swl_step(level_db: np.ndarray, zeta_step: float, rpm_step: float, zeta: float,
                    rpm: np.ndarray) -> float:
    """One control step's vehicle SWL [dB]: 4 bilinear lookups power-summed (contracts.md)."""
    by_rpm = level_db.T
    p = 0.0
    for i in range(rpm.shape[0]):
        p += math.exp(LN10_OVER_10 * bilinear(by_rpm, rpm[i], rpm_step, zeta, zeta_step))
    return 10.0 * math.log10(p)


@njit
def _bilinear_many(level_db: np.ndarray, zeta_step: float, rpm_step: float, zeta: np.ndarray,
                   rpm: np.ndarray, out: np.ndarray) -> None:
    by_rpm = level_db.T
    for k in range(zeta.shape[0]):
        out[k] = bilinear(by_rpm, rpm[k], rpm_step, zeta[k], zeta_step)


def build_swl_table(model: DnnEmission, zeta_step: float = ZETA_STEP, rpm_step: float = RPM_STEP,
                    exponent: float = RPM_LAW_EXPONENT, floor_rpm: float = RPM_FLOOR,
                    reference_rpm: float = REFERENCE_RPM) -> SwlTable:
    """Build the in-loop tables from a DNN (see the module docstring for the steps).

    Raises:
        ValueError: if a step does not divide its range into a whole number of cells.
    """
    n_z = round(math.pi / zeta_step)
    n_r = round(RPM_MAX / rpm_step)
    if abs(n_z * zeta_step - math.pi) > 1e-9 or abs(n_r * rpm_step - RPM_MAX) > 1e-9:
        raise ValueError("zeta_step must divide pi and rpm_step must divide 3000 RPM")
    zeta = np.linspace(0.0, math.pi, n_z + 1)
    rpm = np.linspace(0.0, RPM_MAX, n_r + 1)
    ref_vec = load_emission_data().reference_rpm
    anchor = float(np.mean(ref_vec))
    folded = np.minimum(zeta, math.pi - zeta)  # mirror about the rotor plane
    whole = model.predict(folded, np.broadcast_to(ref_vec, (zeta.size, 4)))
    spectrum_ref = (whole - 10.0 * math.log10(ROTORS_PER_DRONE)
                    + float(rpm_law_db(reference_rpm, anchor, exponent, floor_rpm)))
    gain = rpm_law_db(rpm, reference_rpm, exponent, floor_rpm)
    level = power_sum_db(spectrum_ref, axis=-1)[:, None] + gain[None, :]
    if not np.all(np.isfinite(level)):
        raise RuntimeError("the SWL table is not finite; the DNN assets are corrupt")
    for a in (zeta, rpm, level, spectrum_ref, gain):
        a.setflags(write=False)
    return SwlTable(zeta=zeta, rpm=rpm, level_db=np.ascontiguousarray(level), zeta_step=float(zeta[1]),
                    rpm_step=float(rpm[1]), spectrum_ref_db=spectrum_ref, rpm_gain_db=gain,
                    reference_rpm=float(reference_rpm), anchor_rpm=anchor, rpm_law_exponent=float(exponent),
                    rpm_floor=float(floor_rpm), freqs_hz=band_frequencies())


@cache
def default_swl_table() -> SwlTable:
    """The simulator's table, from the shipped DNN (``sim/assets/emission_dnn.npz``); cached."""
    return build_swl_table(load_dnn())
