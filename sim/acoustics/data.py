"""The DJI Matrice 300 emission measurements and the two seeded train/val/test splits.

210 rows = 30 flight instants (15 hover, 15 yaw manoeuvre) x 7 ground microphones.
An instant is identified by its four rotor speeds (every microphone of one instant
carries the same RPM1..RPM4). Source: NEAPTIDE campaign, doi:10.5281/zenodo.10512044;
packaged as ``sim/assets/m300_emission_measurements.csv``.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from sim.acoustics.bands import N_BANDS, band_frequencies, data_path

ROW_SPLIT_SIZES = (147, 31, 32)
"""Paper's train / validation / test row counts (Section 2.3, Table 2)."""
INSTANT_SPLIT_SIZES = (21, 4, 5)
"""Train / validation / test flight instants (x 7 microphones = 147 / 28 / 35 rows)."""
ROW_SPLIT_SEED = 20240
INSTANT_SPLIT_SEED = 20241


@dataclass(frozen=True)
class EmissionData:
    """The measurement set as arrays (one row per sample, n = 210).

    Attributes:
        freqs_hz: band centre frequencies [Hz], (63,).
        lw_db: whole-drone sound power level per band [dB], (n, 63): the label.
        zeta: radiation angle from the downward vertical [rad], (n,).
        rpm: rotor speeds RPM1..RPM4, (n, 4).
        delta_rpm: rotor-speed deviation from the data's hover reference, (n, 4).
        delta_zeta: angle deviation from the reference angle [rad], (n,).
        c_proc: manoeuvre correction of the Wunderli model [dB], (n,).
        lw_ref_db: reference (hover) spectrum [dB], (63,).
        is_hover: True for hover rows, (n,).
        mic: microphone number 1..7, (n,).
        instant: flight-instant id 0..29 in file order, (n,).
    """

    freqs_hz: np.ndarray
    lw_db: np.ndarray
    zeta: np.ndarray
    rpm: np.ndarray
    delta_rpm: np.ndarray
    delta_zeta: np.ndarray
    c_proc: np.ndarray
    lw_ref_db: np.ndarray
    is_hover: np.ndarray
    mic: np.ndarray
    instant: np.ndarray

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.lw_db.shape[0])

    @property
    def reference_rpm(self) -> np.ndarray:
        """The data's reference rotor speeds (RPM - delta_RPM), (4,): the hover mean."""
        return np.mean(self.rpm - self.delta_rpm, axis=0)


@lru_cache(maxsize=1)
def load_emission_data() -> EmissionData:
    """Read the packaged CSV (cached per process).

    Raises:
        RuntimeError: if the file is inconsistent (band axis or reference spectrum differ per row).
    """
    with open(data_path(), newline="") as fh:
        rows = list(csv.DictReader(fh))
    freqs = band_frequencies()
    for r in rows:
        if not np.array_equal(np.asarray(json.loads(r["freqs[Hz]"])), freqs):
            raise RuntimeError("band frequencies differ between rows of the emission data")

    def col(name: str) -> np.ndarray:
        return np.array([float(r[name]) for r in rows])

    rpm = np.stack([col(f"RPM{i}") for i in range(1, 5)], axis=1)
    lw_ref = np.array([json.loads(r["Lw_Ref"]) for r in rows])
    if not np.allclose(lw_ref, lw_ref[0]):
        raise RuntimeError("Lw_Ref differs between rows of the emission data")
    keys = [tuple(v) for v in rpm]
    ids = {k: i for i, k in enumerate(dict.fromkeys(keys))}
    data = EmissionData(
        freqs_hz=freqs,
        lw_db=np.array([json.loads(r["Lws[dB]"]) for r in rows]),
        zeta=col("zeta[rad]"),
        rpm=rpm,
        delta_rpm=np.stack([col(f"delta_RPM{i}") for i in range(1, 5)], axis=1),
        delta_zeta=col("delta_zeta"),
        c_proc=col("C_proc"),
        lw_ref_db=lw_ref[0],
        is_hover=np.array([r["manoeuvre_name"] == "Hover" for r in rows]),
        mic=np.array([int(r["mic_num"].split("_")[1]) for r in rows]),
        instant=np.array([ids[k] for k in keys]),
    )
    if data.lw_db.shape != (data.n, N_BANDS):
        raise RuntimeError(f"Lws[dB] has shape {data.lw_db.shape}, expected (n, {N_BANDS})")
    return data


@dataclass(frozen=True)
class Split:
    """Row indices of a train / validation / test split, plus the CV groups of the train rows."""

    name: str
    train: np.ndarray
    val: np.ndarray
    test: np.ndarray
    groups: np.ndarray | None
    """Group id per train+val row for group-aware cross-validation (None: rows are independent)."""


def row_split(data: EmissionData, seed: int = ROW_SPLIT_SEED) -> Split:
    """The paper's split: 147 / 31 / 32 rows drawn at random (seeded)."""
    n_tr, n_va, n_te = ROW_SPLIT_SIZES
    if n_tr + n_va + n_te != data.n:
        raise ValueError(f"row split sizes {ROW_SPLIT_SIZES} do not add up to {data.n} rows")
    perm = np.random.default_rng(seed).permutation(data.n)
    return Split("row", np.sort(perm[:n_tr]), np.sort(perm[n_tr : n_tr + n_va]),
                 np.sort(perm[n_tr + n_va :]), None)


def instant_split(data: EmissionData, seed: int = INSTANT_SPLIT_SEED) -> Split:
    """Split by flight instant: 21 / 4 / 5 instants (all 7 microphones of an instant together).

    Stratified by manoeuvre as far as the counts allow (test: 3 hover + 2 yaw or vice versa),
    so that test rotor-speed vectors have never been seen in training.
    """
    rng = np.random.default_rng(seed)
    n_tr, n_va, n_te = INSTANT_SPLIT_SIZES
    inst_hover = np.array([data.is_hover[data.instant == i][0] for i in range(data.instant.max() + 1)])
    hov = rng.permutation(np.flatnonzero(inst_hover))
    yaw = rng.permutation(np.flatnonzero(~inst_hover))
    # Interleave hover and yaw instants so each part gets a near-even share of both.
    order = np.array([x for pair in zip(hov, yaw, strict=True) for x in pair])
    test_i, val_i, train_i = order[:n_te], order[n_te : n_te + n_va], order[n_te + n_va :]
    if len(train_i) != n_tr:
        raise ValueError(f"instant split sizes {INSTANT_SPLIT_SIZES} do not match the data")

    def rows_of(inst: np.ndarray) -> np.ndarray:
        return np.flatnonzero(np.isin(data.instant, inst))

    train, val = rows_of(train_i), rows_of(val_i)
    groups = data.instant[np.concatenate([train, val])]
    return Split("by_instant", train, val, rows_of(test_i), groups)
