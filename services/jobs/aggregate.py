"""The mean over seeds that a controller evaluation reports (one row from several flights).

Every cost term and metric of the evaluation row is the arithmetic mean of the seeds' values
(a seed that lacks one is left out of that mean); counts are rounded; the raw terms are averaged
key by key; the abort reason is the first seed's that aborted; wall time is the sum.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

from hushtune.names import INTEGER_METRICS, METRIC_NAMES, TERM_NAMES


def mean(values: Iterable[Any]) -> float | None:
    """The mean of the values that are not None (None if there are none)."""
    vals = [float(v) for v in values if v is not None]
    return sum(vals) / len(vals) if vals else None


def aggregate(evaluations: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Column values of an evaluation row from the seeds' ``Evaluation.to_dict()``, in seed order.

    Args:
        evaluations: one dict per seed (at least one).

    Returns:
        ``cost``, every name of ``TERM_NAMES`` and ``METRIC_NAMES``, ``raw_terms``,
        ``abort_reason`` and ``eval_wall_time_s``: the model's column names.

    Raises:
        ValueError: no evaluations.
    """
    if not evaluations:
        raise ValueError("evaluations: at least one seed is needed")
    cols: dict[str, Any] = {"cost": mean(e["cost"] for e in evaluations)}
    for t in TERM_NAMES:
        cols[t] = mean(e.get("terms", {}).get(t) for e in evaluations)
    for m in METRIC_NAMES:
        cols[m] = mean(e.get("metrics", {}).get(m) for e in evaluations)
    for m in INTEGER_METRICS:
        if cols[m] is not None:
            cols[m] = round(cols[m])
    raw_keys: set[str] = set().union(*(e.get("raw", {}).keys() for e in evaluations))
    cols["raw_terms"] = {k: mean(e.get("raw", {}).get(k) for e in evaluations) for k in sorted(raw_keys)}
    aborts = [e.get("abort_reason") for e in evaluations if e.get("abort_reason")]
    cols["abort_reason"] = aborts[0] if aborts else None
    cols["eval_wall_time_s"] = sum(float(e.get("wall_time_s") or 0.0) for e in evaluations)
    return cols
