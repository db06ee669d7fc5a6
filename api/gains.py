"""Gain vectors -> named dicts at the API boundary (the store keeps plain 15-lists; ``services.gains``)."""

from __future__ import annotations

from collections.abc import Sequence

from hushtune.names import GAIN_NAMES


def to_named(gains: Sequence[float]) -> dict[str, float]:
    """A 15-vector as `{name: value}`."""
    if len(gains) != len(GAIN_NAMES):
        raise ValueError(f"gains: expected {len(GAIN_NAMES)} values, got {len(gains)}")
    return {n: float(v) for n, v in zip(GAIN_NAMES, gains, strict=True)}

