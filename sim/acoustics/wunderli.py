"""Wunderli's empirical emission regression (paper Section 2.3, ref. [62]), fitted per band.

    L_w(f) = c0(f) + c1(f) dzeta + c2(f) dzeta^2
             + sum_i [a_i(f) dw_i + b_i(f) dw_i^2] + C_proc

dzeta = zeta - zeta_ref [rad] (the data's ``delta_zeta``; the reference is straight down),
dw_i = delta_RPM_i / 2500 (rotor-speed deviation from the data's hover reference, normalised
by the paper's 2500 RPM), i = 1..4, and C_proc the manoeuvre correction [dB] entered with
unit weight as Wunderli defines it. A second-order polynomial without cross terms: the
paper's six inputs (four rotor speeds, angle, C_proc). Fitted by ordinary least squares per
band (the paper used L-BFGS-B on the same quadratic objective; both reach its minimum).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

RPM_NORM = 2500.0
"""Rotor-speed normalisation [RPM] (paper Appendix E)."""


def design_matrix(delta_zeta: np.ndarray, delta_rpm: np.ndarray) -> np.ndarray:
    """Polynomial features, (n, 11): 1, dzeta, dzeta^2, dw_1..4, dw_1..4^2.

    Args:
        delta_zeta: angle deviation [rad], (n,).
        delta_rpm: rotor-speed deviations [RPM], (n, 4).
    """
    dz = np.asarray(delta_zeta, float).reshape(-1, 1)
    dw = np.asarray(delta_rpm, float) / RPM_NORM
    if dw.ndim != 2 or dw.shape[1] != 4 or dw.shape[0] != dz.shape[0]:
        raise ValueError(f"delta_rpm must have shape (n, 4) with n = len(delta_zeta), got {dw.shape}")
    return np.hstack([np.ones_like(dz), dz, dz**2, dw, dw**2])


@dataclass(frozen=True)
class WunderliModel:
    """Fitted coefficients, (11, 63): one column per band."""

    coef: np.ndarray

    def predict(self, delta_zeta: np.ndarray, delta_rpm: np.ndarray, c_proc: np.ndarray) -> np.ndarray:
        """Band levels L_w [dB], (n, 63)."""
        return design_matrix(delta_zeta, delta_rpm) @ self.coef + np.asarray(c_proc, float).reshape(-1, 1)

    def to_npz(self, path: str) -> None:
        """Write the coefficients to ``path`` (.npz)."""
        np.savez(path, coef=self.coef)

    @classmethod
    def from_npz(cls, path: str) -> WunderliModel:
        """Read coefficients written by :meth:`to_npz`."""
        with np.load(path) as z:
            return cls(coef=np.array(z["coef"]))


def fit_wunderli(delta_zeta: np.ndarray, delta_rpm: np.ndarray, c_proc: np.ndarray,
                 lw_db: np.ndarray) -> WunderliModel:
    """Least-squares fit of all bands at once.

    Args:
        delta_zeta: (n,) [rad]; delta_rpm: (n, 4) [RPM]; c_proc: (n,) [dB]; lw_db: (n, 63) [dB].
    """
    x = design_matrix(delta_zeta, delta_rpm)
    y = np.asarray(lw_db, float) - np.asarray(c_proc, float).reshape(-1, 1)
    coef, *_ = np.linalg.lstsq(x, y, rcond=None)
    return WunderliModel(coef=coef)
