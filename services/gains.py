"""The one gains format: ``{name: value}`` over ``hushtune.names.GAIN_NAMES``, or 15 numbers in that order.

Every command and endpoint prints the object form and accepts both (issue 17). The store keeps
plain 15-lists; these functions convert at the edges and pick the gains out of the JSON that
``hushtune tune --json``, ``studies show --json`` and ``evaluate --json`` print, so one command's
output is the next one's input.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from hushtune.errors import FieldError
from hushtune.names import GAIN_NAMES, N_GAINS

MAX_GAIN = 1e6
"""Largest gain accepted anywhere (warm starts, search boxes, stored controllers)."""


def named(gains: Sequence[float]) -> dict[str, float]:
    """A 15-vector as ``{name: value}`` in ``GAIN_NAMES`` order."""
    if len(gains) != N_GAINS:
        raise ValueError(f"gains: expected {N_GAINS} values, got {len(gains)}")
    return {n: float(v) for n, v in zip(GAIN_NAMES, gains, strict=True)}


def _number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def gains_problem(value: Any) -> str | None:
    """Why ``value`` is not a gain set in either form (None when it is one); ranges not checked."""
    if isinstance(value, Mapping):
        unknown = [str(k) for k in value if k not in GAIN_NAMES]
        if unknown:
            shown = ", ".join(repr(k)[:40] for k in unknown[:5])
            return f"unknown gain(s) {shown}; the gains are {', '.join(GAIN_NAMES)}"
        missing = [n for n in GAIN_NAMES if n not in value]
        if missing:
            return f"missing gain(s) {', '.join(missing)}"
        bad = [n for n in GAIN_NAMES if not _number(value[n])]
        return f"{bad[0]} must be a number" if bad else None
    if isinstance(value, list | tuple):
        if len(value) != N_GAINS or not all(_number(v) for v in value):
            return f"need {N_GAINS} numbers in the order {', '.join(GAIN_NAMES)}, or {{name: value}}"
        return None
    return f"need {{name: value}} over {', '.join(GAIN_NAMES)}, or {N_GAINS} numbers in that order"


def as_vector(value: Any, field: str = "gains") -> list[float]:
    """The 15-list of a gain set given in either form, each finite in [0, 1e6].

    Raises:
        FieldError: naming ``field`` (``field.kp_pos`` for one bad gain).
    """
    problem = gains_problem(value)
    if problem:
        raise FieldError(field, problem)
    items = [value[n] for n in GAIN_NAMES] if isinstance(value, Mapping) else value
    vector = [float(v) for v in items]
    for name, v in zip(GAIN_NAMES, vector, strict=True):
        if not (math.isfinite(v) and 0.0 <= v <= MAX_GAIN):
            raise FieldError(f"{field}.{name}", f"must be a finite number in [0, {MAX_GAIN:g}], got {v!r}")
    return vector


def pick(data: Any) -> Any:
    """The gain set inside printed JSON: itself, or its ``gains``, ``best.gains`` or ``best_gains``.

    Returns ``data`` unchanged when none of those holds gains, so the caller's check names it.
    """
    if isinstance(data, Mapping) and gains_problem(data) is not None:
        for path in (("gains",), ("best", "gains"), ("best_gains",)):
            node: Any = data
            for key in path:
                node = node.get(key) if isinstance(node, Mapping) else None
            if node is not None and gains_problem(node) is None:
                return node
    return data
