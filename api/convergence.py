"""Best-so-far curves and their downsampling (pure functions).

A convergence curve is a step function: the best cost stays flat between improvements. The
database returns only the improvements (a window query, see `services/studies/queries.py`), so
the curve is exact with few points; when there are more improvements than the client asked for,
:func:`downsample_steps` keeps the first and the last and spreads the rest evenly over x, so the
shape (early fast descent, late plateaus) is kept and the final best is always present.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass


@dataclass(frozen=True)
class Step:
    """One point of a best-so-far curve: at `x`, the best cost became `best_cost` (trial `trial_number`)."""

    x: float
    best_cost: float
    trial_number: int


def best_so_far(xs: Sequence[float], costs: Sequence[float], numbers: Sequence[int]) -> list[Step]:
    """The improvements of a sequence of costs, in the given order.

    Args:
        xs: x of each trial (evaluation count or seconds), non-decreasing.
        costs: cost of each trial; non-finite costs never count as improvements.
        numbers: trial numbers.

    Returns:
        One :class:`Step` per strict improvement.
    """
    if not (len(xs) == len(costs) == len(numbers)):
        raise ValueError("xs, costs, numbers: must have the same length")
    out: list[Step] = []
    best = math.inf
    for x, c, n in zip(xs, costs, numbers, strict=True):
        if c is not None and math.isfinite(c) and c < best:
            best = c
            out.append(Step(float(x), float(c), int(n)))
    return out


def downsample_steps(steps: Sequence[Step], points: int, x_end: float | None = None) -> list[Step]:
    """Reduce a step curve to at most `points` points, keeping its first and last improvement.

    Args:
        steps: improvements in increasing x.
        points: maximum number of points to return (>= 2).
        x_end: x of the last evaluation; when beyond the last improvement, a final point at
            `x_end` with the final best is appended (so the curve reaches the current budget).

    Returns:
        The kept steps; each is a real improvement, except the optional final point.
    """
    if points < 2:
        raise ValueError("points: must be at least 2")
    tail = []
    if steps and x_end is not None and x_end > steps[-1].x:
        last = steps[-1]
        tail = [Step(float(x_end), last.best_cost, last.trial_number)]
        points -= 1
    if len(steps) <= points:
        return list(steps) + tail
    if points == 1:
        return [steps[-1], *tail]
    # Pick, for each of `points` evenly spaced x targets, the last improvement at or before it.
    x0, x1 = steps[0].x, steps[-1].x
    kept: list[Step] = []
    j = 0
    for k in range(points):
        target = x0 + (x1 - x0) * k / (points - 1)
        while j + 1 < len(steps) and steps[j + 1].x <= target:
            j += 1
        if not kept or kept[-1] is not steps[j]:
            kept.append(steps[j])
    if kept[-1] is not steps[-1]:
        kept.append(steps[-1])
    return kept + tail
