"""Gain vectors <-> named dicts at the API boundary (the store keeps plain 15-lists)."""

from __future__ import annotations

from collections.abc import Sequence

# NOTE: the order of `sim.gains.GAIN_NAMES` (pos, alt, att, hsp, vsp), repeated here so that
# importing the API schemas does not import the simulator; tests/api check the two agree.
GAIN_NAMES: tuple[str, ...] = (
    "kp_pos", "ki_pos", "kd_pos",
    "kp_alt", "ki_alt", "kd_alt",
    "kp_att", "ki_att", "kd_att",
    "kp_hsp", "ki_hsp", "kd_hsp",
    "kp_vsp", "ki_vsp", "kd_vsp",
)  # fmt: skip


def to_named(gains: Sequence[float]) -> dict[str, float]:
    """A 15-vector as `{name: value}`."""
    if len(gains) != len(GAIN_NAMES):
        raise ValueError(f"gains: expected {len(GAIN_NAMES)} values, got {len(gains)}")
    return {n: float(v) for n, v in zip(GAIN_NAMES, gains, strict=True)}


def to_vector(gains: dict[str, float]) -> list[float]:
    """`{name: value}` (all 15 names) as a list in `GAIN_NAMES` order."""
    return [float(gains[n]) for n in GAIN_NAMES]
