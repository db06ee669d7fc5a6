"""2-D rotor table (RPM x V_inf), interpolated bilinearly (``sim.interp.bilinear``).

The simulator's numba kernels receive only the table's arrays
(docs/contracts.md, Rotor): `rpm` and `v_inf` are uniform grids starting at
0, `thrust` and `torque` have shape (n_rpm, n_v). `TableRotor` wraps a table
as a `RotorModel`; `table_forces` is the kernel the simulator can call too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from sim._jit import njit
from sim.interp import bilinear
from sim.rotor._types import Forces, Operand
from sim.rotor.bemt import RPM_TO_RAD_S, check_operating_points

RPM_MAX = 4000.0
V_MAX = 20.0


@dataclass(frozen=True)
class RotorTable:
    """Thrust and torque of one rotor on a uniform (RPM, V_inf) grid.

    Attributes:
        rpm: grid of rotor speeds [rev/min], uniform, from 0, shape (n_rpm,).
        v_inf: grid of axial climb inflows [m/s], uniform, from 0, shape (n_v,).
        thrust: T [N], shape (n_rpm, n_v), float64.
        torque: Q [N m], shape (n_rpm, n_v), float64.
        source: the kind of model the table was built from ("bemt", "surrogate", ...).
    """

    rpm: np.ndarray
    v_inf: np.ndarray
    thrust: np.ndarray
    torque: np.ndarray
    source: str = ""

    def __post_init__(self) -> None:
        for name in ("rpm", "v_inf"):
            grid = getattr(self, name)
            if grid.ndim != 1 or len(grid) < 2 or grid[0] != 0.0:
                raise ValueError(f"{name}: must be a 1-D grid of at least 2 points starting at 0")
            step = np.diff(grid)
            if np.any(step <= 0) or not np.allclose(step, step[0], rtol=1e-9, atol=0.0):
                raise ValueError(f"{name}: grid must be uniform and increasing")
        shape = (len(self.rpm), len(self.v_inf))
        for name in ("thrust", "torque"):
            arr = getattr(self, name)
            if arr.shape != shape or arr.dtype != np.float64:
                raise ValueError(f"{name}: must be float64 of shape {shape}, got {arr.dtype} {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{name}: must be finite everywhere")

    @property
    def rpm_step(self) -> float:
        """Grid step in RPM."""
        return float(self.rpm[1] - self.rpm[0])

    @property
    def v_step(self) -> float:
        """Grid step in V_inf [m/s]."""
        return float(self.v_inf[1] - self.v_inf[0])


@njit
def table_forces(rpm_step, v_step, thrust_tab, torque_tab, rpm, v_inf, thrust, torque):
    """Bilinear T, Q for N points (flat arrays), written into `thrust`, `torque`."""
    for k in range(rpm.shape[0]):
        thrust[k] = bilinear(thrust_tab, rpm[k], rpm_step, v_inf[k], v_step)
        torque[k] = bilinear(torque_tab, rpm[k], rpm_step, v_inf[k], v_step)


class TableRotor:
    """A `RotorModel` that interpolates a `RotorTable` bilinearly.

    Args:
        table: the table; defaults to `default_rotor_table()`.
    """

    kind = "table"

    def __init__(self, table: RotorTable | None = None) -> None:
        self.table = table if table is not None else default_rotor_table()

    def forces(self, rpm: Operand, v_inf: Operand) -> Forces:
        """T [N], Q [N m], P = Q omega [W] over broadcast arrays.

        Raises:
            ValueError: for NaN, negative values or points outside the table.
        """
        tab = self.table
        r, v = check_operating_points(rpm, v_inf, float(tab.rpm[-1]), float(tab.v_inf[-1]))
        t = np.empty(r.size)
        q = np.empty(r.size)
        table_forces(tab.rpm_step, tab.v_step, tab.thrust, tab.torque, r.ravel(), v.ravel(), t, q)
        thrust, torque = t.reshape(r.shape), q.reshape(r.shape)
        return thrust, torque, torque * (r * RPM_TO_RAD_S)


def build_rotor_table(
    model: object,
    rpm_step: float = 10.0,
    v_step: float = 0.25,
    rpm_max: float = RPM_MAX,
    v_max: float = V_MAX,
) -> RotorTable:
    """Tabulate a rotor model's T and Q on a uniform grid.

    Args:
        model: any object with `forces(rpm, v_inf) -> (T, Q, P)`.
        rpm_step, v_step: grid steps [rev/min], [m/s]; must divide the ranges.
        rpm_max, v_max: upper ends of the grid.

    Returns:
        The `RotorTable` (401 x 81 at the defaults).

    Raises:
        ValueError: if a step is not positive or does not divide its range.
    """
    grids = []
    for name, step, top in (("rpm_step", rpm_step, rpm_max), ("v_step", v_step, v_max)):
        if not (math.isfinite(step) and step > 0):
            raise ValueError(f"{name}: must be a positive number, got {step!r}")
        n = round(top / step)
        if n < 1 or abs(n * step - top) > 1e-9 * top:
            raise ValueError(f"{name}: {step} does not divide the range 0..{top}")
        grids.append(np.arange(n + 1) * step)
    rpm, v = grids
    rr, vv = np.meshgrid(rpm, v, indexing="ij")
    t, q, _ = model.forces(rr, vv)  # type: ignore[attr-defined]
    return RotorTable(
        rpm, v, np.ascontiguousarray(t, dtype=np.float64), np.ascontiguousarray(q, dtype=np.float64),
        source=str(getattr(model, "kind", type(model).__name__)),
    )


@lru_cache(maxsize=4)
def default_rotor_table(kind: str = "surrogate") -> RotorTable:
    """The 401 x 81 table (10 RPM x 0.25 m/s) of the default rotor, built once per process.

    Args:
        kind: the model it is built from, "surrogate" (default) or "bemt".

    Raises:
        ValueError: for another kind.
    """
    if kind not in ("surrogate", "bemt"):
        raise ValueError(f"kind: must be 'surrogate' or 'bemt', got {kind!r}")
    from sim.rotor.model import load_rotor_model

    return build_rotor_table(load_rotor_model(kind))
