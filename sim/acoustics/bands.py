"""The 63 one-twelfth-octave bands of the emission data and their A-weighting.

The centre frequencies are read exactly from the measurement file
(``sim/assets/m300_emission_measurements.csv``, column ``freqs[Hz]``): 315 Hz to
11.3 kHz in steps of 2^(1/12). They are NOT the 1/3-octave bands the paper's text
mentions (physics.md, defects list: absorption on the wrong band axis).
"""

from __future__ import annotations

import csv
import json
from functools import lru_cache
from pathlib import Path

import numpy as np

N_BANDS = 63
"""Number of emission bands in the data set."""

_DATA_FILE = "m300_emission_measurements.csv"


ASSETS_DIR = Path(__file__).resolve().parents[1] / "assets"
"""The package's data folder ``sim/assets``."""


def data_path() -> str:
    """Path of the packaged measurement file (``sim/assets``)."""
    return str(ASSETS_DIR / _DATA_FILE)


@lru_cache(maxsize=1)
def _frequencies() -> np.ndarray:
    with open(data_path(), newline="") as fh:
        first = next(csv.DictReader(fh))
    freqs = np.asarray(json.loads(first["freqs[Hz]"]), dtype=np.float64)
    if freqs.shape != (N_BANDS,):
        raise RuntimeError(f"expected {N_BANDS} band frequencies in {_DATA_FILE}, got {freqs.shape}")
    freqs.setflags(write=False)
    return freqs


def band_frequencies() -> np.ndarray:
    """Band centre frequencies [Hz], shape (63,), read-only, exactly as in the data file."""
    return _frequencies()


def a_weighting_db(freq_hz: np.ndarray | float) -> np.ndarray:
    """IEC 61672-1 A-weighting at the given frequencies.

    A(f) = 20 log10(R_A(f)) + 2.00 dB with
    R_A = 12194^2 f^4 / ((f^2 + 20.6^2) sqrt((f^2 + 107.7^2)(f^2 + 737.9^2)) (f^2 + 12194^2)).

    Args:
        freq_hz: frequencies [Hz], any shape, all > 0.

    Returns:
        A-weighting [dB], same shape (0.0 dB at 1 kHz to within 0.002 dB).

    Raises:
        ValueError: if a frequency is not finite and positive.
    """
    f = np.asarray(freq_hz, dtype=np.float64)
    if not np.all(np.isfinite(f)) or np.any(f <= 0.0):
        raise ValueError("freq_hz must be finite and > 0")
    f2 = f * f
    ra = (12194.0**2 * f2 * f2) / (
        (f2 + 20.6**2) * np.sqrt((f2 + 107.7**2) * (f2 + 737.9**2)) * (f2 + 12194.0**2)
    )
    return 20.0 * np.log10(ra) + 2.00


@lru_cache(maxsize=1)
def _band_a_weighting() -> np.ndarray:
    a = a_weighting_db(_frequencies())
    a.setflags(write=False)
    return a


def band_a_weighting_db() -> np.ndarray:
    """A-weighting [dB] at each of the 63 band centre frequencies, shape (63,)."""
    return _band_a_weighting()


def band_index(freq_hz: float, rel_tol: float = 1e-3) -> int:
    """Index of the band whose centre frequency is ``freq_hz``.

    Args:
        freq_hz: a band centre frequency [Hz].
        rel_tol: relative tolerance of the match (the bands are 5.9 % apart).

    Returns:
        The band index in 0..62.

    Raises:
        ValueError: if no band has this centre frequency.
    """
    freqs = _frequencies()
    f = float(freq_hz)
    i = int(np.argmin(np.abs(freqs - f)))
    if not np.isfinite(f) or abs(freqs[i] - f) > rel_tol * freqs[i]:
        raise ValueError(
            f"freq_hz={freq_hz!r} is not a band centre frequency "
            f"(bands are 1/12 octave, {freqs[0]:.1f} Hz to {freqs[-1]:.1f} Hz)"
        )
    return i


def power_sum_db(levels_db: np.ndarray, axis: int = -1) -> np.ndarray:
    """Energetic sum 10 log10(sum 10^(L/10)) of levels [dB] along ``axis``."""
    levels = np.asarray(levels_db, dtype=np.float64)
    peak = np.max(levels, axis=axis, keepdims=True)
    # NOTE: factor out the peak so 10^(L/10) cannot overflow for large levels.
    out = peak + 10.0 * np.log10(np.sum(10.0 ** ((levels - peak) / 10.0), axis=axis, keepdims=True))
    return np.squeeze(out, axis=axis)
