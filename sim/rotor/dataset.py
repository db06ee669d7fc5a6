"""The BEMT sweep the rotor surrogate learns from (paper Section 2.1, Table 1).

Paper: 0-4000 RPM x 1-20 m/s, 8,000 samples, 80/20 split. We include hover:
10,000 samples by default, of which 5 % sit exactly at V_inf = 0 and the
rest are drawn uniformly over 0-4000 RPM x 0-20 m/s; seeded, so
`python -m sim.rotor.dataset` always writes the same file (git-ignored
`data/rotor_dataset.npz`; training regenerates it in memory unless given `--dataset`).

Stored per sample: rpm, v_inf, raw (unclipped) BEMT thrust and torque, and
the six clipped outputs T, Q, P, CT, CQ, CP of `BemtRotor.evaluate`.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sim.rotor.bemt import BemtRotor, coefficients, propulsive
from sim.rotor.table import RPM_MAX, V_MAX

DEFAULT_PATH = Path(__file__).resolve().parents[2] / "data" / "rotor_dataset.npz"
DEFAULT_SAMPLES = 10_000
DEFAULT_SEED = 20_240_601
HOVER_FRACTION = 0.05
VALIDATION_FRACTION = 0.2
OUTPUTS = ("T", "Q", "P", "CT", "CQ", "CP")


@dataclass(frozen=True)
class RotorDataset:
    """A BEMT sweep with its train/validation split.

    Attributes:
        rpm, v_inf: operating points [rev/min], [m/s], shape (N,).
        thrust_raw, torque_raw: unclipped BEMT T [N], Q [N m], shape (N,).
        outputs: the six clipped outputs, each shape (N,).
        train_idx, val_idx: disjoint index arrays (80 % / 20 %).
        seed: the seed that produced it.
    """

    rpm: np.ndarray
    v_inf: np.ndarray
    thrust_raw: np.ndarray
    torque_raw: np.ndarray
    outputs: dict[str, np.ndarray]
    train_idx: np.ndarray
    val_idx: np.ndarray
    seed: int

    def save(self, path: Path | str) -> None:
        """Write the data set to an `.npz` file (parent folders created)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        outputs: dict[str, Any] = {f"out_{k}": v for k, v in self.outputs.items()}
        np.savez_compressed(
            path, rpm=self.rpm, v_inf=self.v_inf, thrust_raw=self.thrust_raw, torque_raw=self.torque_raw,
            train_idx=self.train_idx, val_idx=self.val_idx, seed=np.int64(self.seed), **outputs,
        )

    @classmethod
    def load(cls, path: Path | str) -> RotorDataset:
        """Read a data set written by `save`."""
        with np.load(path) as z:
            return cls(
                z["rpm"], z["v_inf"], z["thrust_raw"], z["torque_raw"],
                {k: z[f"out_{k}"] for k in OUTPUTS}, z["train_idx"], z["val_idx"], int(z["seed"]),
            )


def sample_points(n_samples: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Seeded operating points: uniform over the sweep plus a hover line (V_inf = 0)."""
    if not isinstance(n_samples, int) or n_samples < 10:
        raise ValueError(f"n_samples: must be an integer >= 10, got {n_samples!r}")
    rng = np.random.default_rng(seed)
    n_hover = round(HOVER_FRACTION * n_samples)
    rpm = rng.uniform(0.0, RPM_MAX, n_samples)
    v = rng.uniform(0.0, V_MAX, n_samples)
    v[:n_hover] = 0.0
    order = rng.permutation(n_samples)
    return rpm[order], v[order]


def make_dataset(
    n_samples: int = DEFAULT_SAMPLES, seed: int = DEFAULT_SEED, model: BemtRotor | None = None
) -> RotorDataset:
    """Run the BEMT over the sweep and split 80/20 (both seeded).

    Args:
        n_samples: number of samples (>= 8000 for the shipped surrogate).
        seed: seed of the points and of the split.
        model: the BEMT to sample; defaults to the default geometry.

    Returns:
        The `RotorDataset`.
    """
    model = model if model is not None else BemtRotor()
    rpm, v = sample_points(n_samples, seed)
    t_raw, q_raw, _ = model.raw_forces(rpm, v)
    t, q = propulsive(t_raw, q_raw)
    outputs = coefficients(t, q, rpm, model.geometry.rho, model.geometry.diameter)
    perm = np.random.default_rng(seed + 1).permutation(n_samples)
    n_val = round(VALIDATION_FRACTION * n_samples)
    return RotorDataset(
        rpm, v, t_raw, q_raw, outputs, np.sort(perm[n_val:]), np.sort(perm[:n_val]), seed
    )


def main(argv: Sequence[str] | None = None) -> int:
    """CLI: generate the data set and write it to `--out`."""
    parser = argparse.ArgumentParser(prog="python -m sim.rotor.dataset", description="Write the BEMT sweep.")
    parser.add_argument("--samples", type=int, default=DEFAULT_SAMPLES, help="number of samples")
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED, help="seed of points and split")
    parser.add_argument("--out", type=Path, default=DEFAULT_PATH, help="output .npz path")
    args = parser.parse_args(argv)
    try:
        ds = make_dataset(args.samples, args.seed)
    except ValueError as exc:
        print(f"sim.rotor.dataset: error: {exc}", file=sys.stderr)
        return 2
    ds.save(args.out)
    n_zero = int(np.sum(ds.outputs["T"] == 0.0))
    print(
        f"wrote {args.out}: {len(ds.rpm)} samples ({len(ds.train_idx)} train / {len(ds.val_idx)} val), "
        f"{int(np.sum(ds.v_inf == 0))} at hover, {n_zero} outside the propulsive state (T = 0)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
