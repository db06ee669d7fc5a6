"""Turn a `StudySpec` into what the scheduler needs: a Scenario dict and a warm-start vector.

Resolution happens once, when the study is created, and the results are stored
on the study row (``scenario``, ``scenario_key``, ``warm_start_gains``), so a
resumed study never depends on a mission or controller that changed since.
"""

from __future__ import annotations

from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from services.store.models import Controller, Mission
from services.studies.spec import StudySpec


def build_scenario(spec: StudySpec, session: Session | None = None) -> dict[str, Any]:
    """The ``Scenario.to_dict()`` of a spec: mission, turbulence and cost weights.

    A mission name is looked up in the packaged missions first, then in the
    ``missions`` table (when ``session`` is given).

    Raises:
        ValueError: naming ``mission``, ``turbulence.settings`` or ``cost_weights``.
    """
    from sim.missions import MISSION_NAMES, load_mission
    from sim.missions import Mission as SimMission
    from sim.params import CostWeights, Scenario, TurbulenceSettings

    if isinstance(spec.mission, str):
        if spec.mission in MISSION_NAMES:
            mission = load_mission(spec.mission)
        else:
            row = None
            if session is not None:
                row = session.scalar(select(Mission).where(Mission.name == spec.mission))
            if row is None:
                known = ", ".join(MISSION_NAMES)
                raise ValueError(
                    f"mission: unknown mission {spec.mission!r}; use one of {known} or waypoints"
                )
            mission = SimMission.from_waypoints(row.waypoints, name=row.name)
    else:
        try:
            mission = SimMission.from_waypoints([w.model_dump() for w in spec.mission], name="custom")
        except (TypeError, ValueError) as exc:
            raise ValueError(f"mission: {exc}") from None
    turb_kwargs: dict[str, Any] = dict(spec.turbulence.settings)
    for forbidden in ("enabled", "seed_mode", "fixed_seed"):
        if forbidden in turb_kwargs:
            raise ValueError(f"turbulence.settings.{forbidden}: set it through turbulence.enabled/seeding")
    try:
        turbulence = TurbulenceSettings(enabled=spec.turbulence.enabled, **turb_kwargs)
    except TypeError as exc:
        raise ValueError(f"turbulence.settings: {exc}") from None
    weights = CostWeights()
    if spec.cost_weights:
        import dataclasses

        weights = dataclasses.replace(weights, **spec.cost_weights)
    return Scenario(mission=mission, turbulence=turbulence, cost_weights=weights).to_dict()


def scenario_key(scenario: dict[str, Any]) -> str:
    """The sha256 key of a scenario dict (``Scenario.key``)."""
    from sim.params import Scenario

    return Scenario.from_dict(scenario).key()


def resolve_warm_start(spec: StudySpec, session: Session | None = None) -> list[float] | None:
    """The warm-start gain vector of a spec (15 floats) or ``None``.

    Raises:
        ValueError: naming ``warm_start`` when a controller is unknown.
    """
    ws = spec.warm_start
    if ws is None:
        return None
    if isinstance(ws, list):
        return [float(g) for g in ws]
    if isinstance(ws, str):
        if ws == "ziegler-nichols":
            return _ziegler_nichols(session)
        from sim.gains import named_gains

        return [float(g) for g in named_gains(ws)]
    if session is None:
        raise ValueError("warm_start.controller: needs the database to look the controller up")
    ref = ws.controller
    stmt = select(Controller).where(Controller.id == ref if isinstance(ref, int) else Controller.name == ref)
    row = session.scalar(stmt)
    if row is None:
        raise ValueError(f"warm_start.controller: no controller {ref!r}")
    return [float(g) for g in row.gains]


def _ziegler_nichols(session: Session | None) -> list[float]:
    """The automated Ziegler-Nichols gains: a stored controller if present, else computed."""
    if session is not None:
        row = session.scalar(select(Controller).where(Controller.source == "ziegler-nichols").limit(1))
        if row is not None:
            return [float(g) for g in row.gains]
    try:
        from services.baseline import ziegler_nichols as zn
    except ImportError as exc:  # pragma: no cover - depends on the baseline package
        raise ValueError("warm_start: the automated Ziegler-Nichols baseline is not available") from exc
    for name in ("automated_gains", "tune", "ziegler_nichols", "run"):
        fn = getattr(zn, name, None)
        if callable(fn):
            result = fn()
            gains = getattr(result, "gains", result)
            return [float(g) for g in gains]
    raise ValueError("warm_start: the automated Ziegler-Nichols baseline has no entry point")
