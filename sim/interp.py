"""Interpolation on uniform grids for the numba kernels: each rule written once.

The simulator's tables live on uniform grids that start at 0: the rotor's thrust and
torque over (RPM, V_inf), the source SWL over (zeta, RPM), the noise map's received
energy over (zeta, d). The airfoil polars live on a uniform grid over one turn of the
angle of attack. Two rules cover them:

- ``bilinear``: the table value at (x, y), clamped to the grid's edges (a coordinate below
  0 or past the last node takes the edge value). ``bilinear_at`` is the same blend on
  fractional grid indices that the caller has already bounded, without the clamp.
- ``wrapped_cell``: an angle wrapped into [-pi, pi) (``wrap_angle``) and located on the
  grid, for the polars' linear lookup.

Notes:
    Order of operations: ``bilinear_at`` blends along axis 0 first, then along axis 1.
    A table blended along axis 1 first (the acoustic tables) is passed transposed,
    ``values.T``, with its coordinates swapped. That performs the same floating-point
    operations in the same order, so results stay bit-identical to the earlier copies.
"""

from __future__ import annotations

import math

import numpy as np

from sim._jit import njit


@njit
def lerp(a: float, b: float, w: float) -> float:
    """``a`` at ``w = 0``, ``b`` at ``w = 1``, linear in between (and beyond)."""
    return a * (1.0 - w) + b * w


@njit
def clamp_index(f: float, n: int) -> float:
    """A fractional grid index clamped to the grid ``[0, n - 1]`` (NaN passes through)."""
    if f < 0.0:
        f = 0.0
    elif f > n - 1.0:
        f = n - 1.0
    return f


@njit
def cell(f: float, n: int) -> tuple[int, float]:
    """``(i, w)``: the cell ``[i, i + 1]`` holding index ``f >= 0`` and the weight of node ``i + 1``.

    The cell is capped at ``n - 2`` so that the last node is reached with ``w = 1``.
    """
    i = int(f)
    if i > n - 2:
        i = n - 2
    return i, f - i


@njit
def bilinear_at(values: np.ndarray, fx: float, fy: float) -> float:
    """Bilinear value of ``values[nx, ny]`` at fractional indices ``(fx, fy) >= 0`` (axis 0 first)."""
    nx, ny = values.shape
    i, wx = cell(fx, nx)
    j, wy = cell(fy, ny)
    low = lerp(values[i, j], values[i + 1, j], wx)
    high = lerp(values[i, j + 1], values[i + 1, j + 1], wx)
    return lerp(low, high, wy)


@njit
def linear(values: np.ndarray, x: float, x_step: float) -> float:
    """Linear value of ``values[n]`` on a uniform grid from 0 (node ``i`` at ``i * x_step``), clamped."""
    i, w = cell(clamp_index(x / x_step, values.shape[0]), values.shape[0])
    return lerp(values[i], values[i + 1], w)


@njit
def bilinear(values: np.ndarray, x: float, x_step: float, y: float, y_step: float) -> float:
    """Bilinear value of ``values[nx, ny]`` on uniform grids from 0, clamped to the edges.

    Args:
        values: the table [nx, ny].
        x, y: the point, in the grids' units.
        x_step, y_step: the grid steps (node ``i`` sits at ``i * x_step``).
    """
    nx, ny = values.shape
    return bilinear_at(values, clamp_index(x / x_step, nx), clamp_index(y / y_step, ny))


@njit
def wrap_angle(a: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit
def wrapped_cell(alpha: float, alpha0: float, dalpha: float, n: int) -> tuple[int, float]:
    """``(i, w)`` of angle ``alpha`` [rad], wrapped into [-pi, pi), on the grid ``alpha0 + k dalpha``.

    The cell index is clamped to ``[0, n - 2]``; ``w`` is not (the grid is meant to cover
    the whole turn, so it stays in [0, 1]).
    """
    x = (wrap_angle(alpha) - alpha0) / dalpha
    i = math.floor(x)
    if i < 0:
        i = 0
    if i > n - 2:
        i = n - 2
    return i, x - i
