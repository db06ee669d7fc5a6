"""Emission models at run time: numpy inference of the trained DNN and the RPM law.

The DNN (paper Table 2) maps x = (zeta [rad], RPM1, RPM2, RPM3, RPM4) -- five inputs, each
standardised by the mean and standard deviation of its training rows -- to the 63-band
whole-drone sound power level L_w [dB] (outputs de-standardised per band). Hidden layers use
LeakyReLU. Two structures, chosen by the training search:

- ``joint``: one MLP over all five inputs;
- ``additive``: L_w = g(zeta) + h(RPM1..4), a directivity MLP plus an operating-state MLP
  summed in dB -- the separation Wunderli's regression makes, with learned terms. On this
  data zeta takes one value per microphone and the RPMs one set per flight instant, so the
  joint net has to learn 30 x 7 cells from 147 rows; the additive one 30 + 7 effects.

Weights come from a small ``.npz`` written by ``python -m sim.acoustics.train``; no torch at
run time.

RPM law (outside the data): the measurements span only 2,470-2,950 RPM per rotor and
2,698-2,729 RPM in the mean over the four rotors, so a level-versus-speed exponent cannot be
identified from them (fits of broadband level on 10 log10 of the mean RPM give n = 24 to 113
depending on the subset, with correlation r = 0.2-0.3: scatter, not physics). We take the
exponent from the literature: sound power proportional to the 5th power of tip speed
(trailing-edge broadband self-noise, Brooks, Pope & Marcolini 1989, NASA RP-1218; compact
dipole loading noise would give 6):

    L(omega) = L(omega_ref) + 10 n log10(omega / omega_ref),   n = 5,

tip speed being omega R with fixed R, so the ratio of tip speeds is the ratio of RPMs.
Below ``RPM_FLOOR`` the level is held at its value there so the table stays finite at 0 RPM
(an idle or stopped rotor then counts as a quiet floor, 50 dB below the 2,500 RPM level).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from sim._blas import one_thread_blas
from sim.acoustics.bands import ASSETS_DIR, N_BANDS

RPM_LAW_EXPONENT = 5.0
"""n in L ~ 10 n log10(tip speed): sound power ~ tip speed^5 (see module docstring)."""
RPM_FLOOR = 250.0
"""Rotor speed [RPM] below which the emitted level is held constant (finite table at 0 RPM)."""
REFERENCE_RPM = 2500.0
"""Nominal reference rotor speed [RPM] of the in-loop table (paper Appendix E)."""
ROTORS_PER_DRONE = 4
"""The data's label is the whole drone (4 rotors); one rotor is 10 log10(4) dB below."""

DEFAULT_DNN_FILE = "emission_dnn.npz"
"""Default emission DNN: trained on the row split's train + validation rows (178 samples)."""


def rpm_law_db(rpm: np.ndarray | float, ref_rpm: float, exponent: float = RPM_LAW_EXPONENT,
               floor_rpm: float = RPM_FLOOR) -> np.ndarray:
    """Level change [dB] of a rotor running at ``rpm`` relative to ``ref_rpm``.

    Args:
        rpm: rotor speed(s) [RPM], >= 0, any shape.
        ref_rpm: reference speed [RPM], > 0.
        exponent: n of the power law (sound power ~ tip speed^n).
        floor_rpm: speeds below this are treated as this speed.

    Returns:
        10 n log10(max(rpm, floor) / ref_rpm) [dB], same shape as ``rpm``.

    Raises:
        ValueError: if ``rpm`` is negative or not finite, or ``ref_rpm`` / ``floor_rpm`` <= 0.
    """
    w = np.asarray(rpm, dtype=np.float64)
    if not np.all(np.isfinite(w)) or np.any(w < 0.0):
        raise ValueError("rpm must be finite and >= 0")
    if not (ref_rpm > 0.0 and floor_rpm > 0.0):
        raise ValueError("ref_rpm and floor_rpm must be > 0")
    return 10.0 * exponent * np.log10(np.maximum(w, floor_rpm) / ref_rpm)


def _leaky_relu(x: np.ndarray, slope: float) -> np.ndarray:
    return np.where(x > 0.0, x, slope * x)


def _mlp(x: np.ndarray, weights: tuple[np.ndarray, ...], biases: tuple[np.ndarray, ...],
         slope: float) -> np.ndarray:
    """Dense layers with LeakyReLU between them (none after the last), the same bits in any process."""
    last = len(weights) - 1
    with one_thread_blas():
        for i, (wi, bi) in enumerate(zip(weights, biases, strict=True)):
            x = x @ wi + bi
            if i < last:
                x = _leaky_relu(x, slope)
    return x


@dataclass(frozen=True)
class DnnEmission:
    """The trained emission DNN as plain arrays.

    Attributes:
        weights: per layer (n_in, n_out) matrices of the main MLP: over all five standardised
            inputs (``joint``) or over the four RPMs only (``additive``).
        biases: per layer (n_out,) vectors of the main MLP.
        x_mean, x_std: input standardisation, (5,) for (zeta, RPM1..RPM4).
        y_mean, y_std: output de-standardisation per band, (63,).
        slope: LeakyReLU negative slope.
        meta: training metadata (hyperparameters, split, seed).
        directivity_weights, directivity_biases: the g(zeta) MLP of the ``additive``
            structure; empty for ``joint``.
    """

    weights: tuple[np.ndarray, ...]
    biases: tuple[np.ndarray, ...]
    x_mean: np.ndarray
    x_std: np.ndarray
    y_mean: np.ndarray
    y_std: np.ndarray
    slope: float
    meta: dict
    directivity_weights: tuple[np.ndarray, ...] = ()
    directivity_biases: tuple[np.ndarray, ...] = ()

    @property
    def structure(self) -> str:
        """``additive`` (g(zeta) + h(RPMs)) or ``joint`` (one MLP over all inputs)."""
        return "additive" if self.directivity_weights else "joint"

    def predict(self, zeta: np.ndarray | float, rpm: np.ndarray) -> np.ndarray:
        """Whole-drone band levels L_w [dB].

        Args:
            zeta: radiation angle from the downward vertical [rad], shape (...); the data
                cover 0..pi/2.
            rpm: the four rotor speeds [RPM], shape (..., 4); the leading axes broadcast with
                those of ``zeta``.

        Returns:
            L_w [dB], shape (broadcast(...), 63).

        Raises:
            ValueError: if ``rpm`` does not end in 4 or inputs are not finite.
        """
        w = np.asarray(rpm, dtype=np.float64)
        if w.ndim == 0 or w.shape[-1] != 4:
            raise ValueError(f"rpm must have shape (..., 4), got {w.shape}")
        z = np.asarray(zeta, dtype=np.float64)
        lead = np.broadcast_shapes(z.shape, w.shape[:-1])
        z = np.broadcast_to(z, lead)
        w = np.broadcast_to(w, (*lead, 4))
        if not (np.all(np.isfinite(z)) and np.all(np.isfinite(w))):
            raise ValueError("zeta and rpm must be finite")
        x = (np.concatenate([z[..., None], w], axis=-1) - self.x_mean) / self.x_std
        if self.directivity_weights:
            out = (_mlp(x[..., 1:], self.weights, self.biases, self.slope)
                   + _mlp(x[..., :1], self.directivity_weights, self.directivity_biases, self.slope))
        else:
            out = _mlp(x, self.weights, self.biases, self.slope)
        return out * self.y_std + self.y_mean

    def to_npz(self, path: str | Path) -> None:
        """Write the model to ``path`` (.npz, float64 arrays + JSON metadata)."""
        arrays: dict[str, Any] = {f"w{i}": w for i, w in enumerate(self.weights)}
        arrays.update({f"b{i}": b for i, b in enumerate(self.biases)})
        arrays.update({f"gw{i}": w for i, w in enumerate(self.directivity_weights)})
        arrays.update({f"gb{i}": b for i, b in enumerate(self.directivity_biases)})
        np.savez(path, x_mean=self.x_mean, x_std=self.x_std, y_mean=self.y_mean, y_std=self.y_std,
                 slope=np.float64(self.slope), meta=np.array(json.dumps(self.meta)), **arrays)

    @classmethod
    def from_npz(cls, path: str | Path) -> DnnEmission:
        """Read a model written by :meth:`to_npz`."""
        with np.load(path) as z:
            n_layers = sum(1 for k in z.files if k.startswith("w"))
            n_dir = sum(1 for k in z.files if k.startswith("gw"))
            model = cls(
                weights=tuple(np.array(z[f"w{i}"]) for i in range(n_layers)),
                biases=tuple(np.array(z[f"b{i}"]) for i in range(n_layers)),
                x_mean=np.array(z["x_mean"]), x_std=np.array(z["x_std"]),
                y_mean=np.array(z["y_mean"]), y_std=np.array(z["y_std"]),
                slope=float(z["slope"]), meta=json.loads(str(z["meta"])),
                directivity_weights=tuple(np.array(z[f"gw{i}"]) for i in range(n_dir)),
                directivity_biases=tuple(np.array(z[f"gb{i}"]) for i in range(n_dir)),
            )
        if model.y_mean.shape != (N_BANDS,) or model.x_mean.shape != (5,):
            raise ValueError(f"{path}: not an emission DNN (expected 5 inputs and {N_BANDS} outputs)")
        return model


@lru_cache(maxsize=4)
def load_dnn(name: str = DEFAULT_DNN_FILE) -> DnnEmission:
    """Load a packaged DNN from ``sim/assets`` (cached). The default is the shipped model."""
    path = ASSETS_DIR / name
    if not path.exists():
        raise FileNotFoundError(f"{path} is missing; run `python -m sim.acoustics.train` to create it")
    return DnnEmission.from_npz(path)
