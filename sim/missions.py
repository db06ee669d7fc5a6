"""Waypoint missions: the two reference missions and user-defined ones.

A mission is a start point and an ordered list of waypoints ``(x, y, z,
cruise_speed)`` in metres, world frame, z up (physics.md, Missions). A
``cruise_speed`` of ``None`` means the vehicle's horizontal speed limit.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

#: Bounds a user-defined mission must respect (issue 3, Missions), shared with the study spec and the
#: API schemas.
from hushtune.names import MAX_ALTITUDE_M, MAX_COORDINATE_M, MAX_CRUISE_SPEED_M_S, MAX_WAYPOINTS

Waypoint = tuple[float, float, float, float | None]


@dataclass(frozen=True)
class Mission:
    """An ordered waypoint list.

    Attributes:
        name: Identifier (``"training_composite"``, ``"unseen_test"`` or user-chosen).
        waypoints: ``(x, y, z, cruise_speed_m_s | None)`` per waypoint [m, m, m, m/s].
        start: Start position [m]; the vehicle starts at rest there.
    """

    name: str
    waypoints: tuple[Waypoint, ...]
    start: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        _validate(self.waypoints, self.start)

    @classmethod
    def from_waypoints(
        cls,
        waypoints: list[dict[str, Any]] | list[list[float]],
        name: str = "custom",
        start: tuple[float, float, float] | list[float] = (0.0, 0.0, 0.0),
    ) -> Mission:
        """Build a mission from dicts ``{x, y, z, cruise_speed_m_s?}`` or ``[x, y, z(, speed)]`` lists.

        Raises:
            ValueError: naming the offending field (e.g. ``waypoints[3].z``).
            TypeError: if ``waypoints`` is not a list.
        """
        if not isinstance(waypoints, list | tuple):
            raise TypeError("waypoints must be a list of {x, y, z, cruise_speed_m_s} objects")
        parsed: list[Waypoint] = []
        for i, wp in enumerate(waypoints):
            if isinstance(wp, dict):
                unknown = set(wp) - {"x", "y", "z", "cruise_speed_m_s"}
                if unknown:
                    raise ValueError(f"waypoints[{i}]: unknown field(s) {sorted(unknown)}")
                vals = []
                for key in ("x", "y", "z"):
                    if key not in wp:
                        raise ValueError(f"waypoints[{i}].{key} is missing")
                    vals.append(_number(wp[key], f"waypoints[{i}].{key}"))
                speed = wp.get("cruise_speed_m_s")
            elif isinstance(wp, list | tuple) and len(wp) in (3, 4):
                vals = [_number(v, f"waypoints[{i}][{j}]") for j, v in enumerate(wp[:3])]
                speed = wp[3] if len(wp) == 4 else None
            else:
                raise ValueError(f"waypoints[{i}] must be an object {{x, y, z}} or a list [x, y, z]")
            sp = None if speed is None else _number(speed, f"waypoints[{i}].cruise_speed_m_s")
            parsed.append((vals[0], vals[1], vals[2], sp))
        st = tuple(_number(v, f"start[{j}]") for j, v in enumerate(start))
        if len(st) != 3:
            raise ValueError("start must have 3 coordinates")
        return cls(name=name, waypoints=tuple(parsed), start=st)  # type: ignore[arg-type]

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe form (``from_dict`` inverts it)."""
        return {
            "name": self.name,
            "start": list(self.start),
            "waypoints": [
                {"x": x, "y": y, "z": z, "cruise_speed_m_s": s} for (x, y, z, s) in self.waypoints
            ],
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Mission:
        """Inverse of :meth:`to_dict`; also accepts the ``missions.json`` entry layout."""
        if not isinstance(d, dict) or "waypoints" not in d:
            raise ValueError("mission must be an object with a 'waypoints' list")
        return cls.from_waypoints(d["waypoints"], name=str(d.get("name", "custom")),
                                  start=d.get("start", (0.0, 0.0, 0.0)))


def _number(v: Any, field: str) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ValueError(f"{field} must be a number, got {v!r}")
    return float(v)


def _validate(waypoints: tuple[Waypoint, ...], start: tuple[float, float, float]) -> None:
    if not 1 <= len(waypoints) <= MAX_WAYPOINTS:
        raise ValueError(f"waypoints: need 1 to {MAX_WAYPOINTS} waypoints, got {len(waypoints)}")
    for j, c in enumerate(start):
        if not math.isfinite(c) or abs(c) > MAX_COORDINATE_M:
            raise ValueError(f"start[{j}] must be finite and within {MAX_COORDINATE_M:g} m")
    for i, (x, y, z, s) in enumerate(waypoints):
        for key, c in (("x", x), ("y", y)):
            if not math.isfinite(c) or abs(c) > MAX_COORDINATE_M:
                raise ValueError(f"waypoints[{i}].{key} must be finite and within +-{MAX_COORDINATE_M:g} m")
        if not math.isfinite(z) or not 0.0 <= z <= MAX_ALTITUDE_M:
            raise ValueError(f"waypoints[{i}].z must be an altitude in [0, {MAX_ALTITUDE_M:g}] m")
        if s is not None and (not math.isfinite(s) or not 0.0 < s <= MAX_CRUISE_SPEED_M_S):
            raise ValueError(
                f"waypoints[{i}].cruise_speed_m_s must be in (0, {MAX_CRUISE_SPEED_M_S:g}] m/s or null"
            )


@cache
def _reference_missions() -> dict[str, Any]:
    text = (Path(__file__).resolve().parent / "assets" / "missions.json").read_text()
    return json.loads(text)


#: Names of the packaged missions.
MISSION_NAMES = ("training_composite", "unseen_test")


def load_mission(name: str) -> Mission:
    """Load a packaged mission (``training_composite`` or ``unseen_test``).

    Raises:
        ValueError: for an unknown name.
    """
    if name not in MISSION_NAMES:
        raise ValueError(f"mission: unknown name {name!r}; use one of {', '.join(MISSION_NAMES)}")
    entry = _reference_missions()[name]
    return Mission.from_waypoints(entry["waypoints"], name=name, start=tuple(entry["start"]))
