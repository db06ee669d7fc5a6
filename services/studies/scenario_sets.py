"""Resolve a spec's ``scenarios`` into the stored scenario set, and read it back.

Resolution happens once, when the study is created (``services.studies.service.create_study``),
before the row is written, with the same checks as the study's own scenario
(``services.studies.resolve.build_scenario``): every error is a :class:`FieldError` naming the
request's field (``scenarios.entries.2.wind``, ``scenarios.heldout.generate.missions``).

The stored value (``studies.scenario_set``) is ``{"train": ScenarioSet.to_dict(), "heldout":
ScenarioSet.to_dict() | None}`` (``sim.scenario_set``). The scheduler sends only ``train``
(:func:`payload`) with every trial; ``heldout`` is sent once, with the best gains, after the
study has ended (:func:`heldout_payload`), so the optimizer never sees it.
"""

from __future__ import annotations

from typing import Any

from sqlalchemy.orm import Session

from hushtune.errors import FieldError
from services.studies.resolve import build_scenario
from services.studies.spec import (
    PhysicsSpec,
    ScenarioEntrySpec,
    StudySpec,
    TurbulenceSpec,
    _ScenarioList,
)

SET_KEY = "scenario_set"
"""The payload key of a scenario set (``sim.scenario_set.SET_KEY``)."""
_WIND_SETTINGS = ("wind_speed_6m_m_s", "wind_from_deg")


def _turbulence(spec: StudySpec, level: str | None) -> TurbulenceSpec:
    if level is None:
        return spec.turbulence
    if level == "off":
        return TurbulenceSpec(enabled=False)
    settings = {k: v for k, v in spec.turbulence.settings.items() if k != "w20_knots"}
    return TurbulenceSpec(enabled=True, settings=settings, intensity=level)  # type: ignore[arg-type]


def _physics(entry: ScenarioEntrySpec, spec: StudySpec, where: str) -> PhysicsSpec:
    phys = entry.physics or spec.physics
    if entry.wind is None:
        return phys
    if phys.preset != "realistic":
        raise FieldError(
            f"{where}.wind", 'a steady wind needs the realistic physics preset (physics: "realistic")'
        )
    clash = [k for k in _WIND_SETTINGS if k in phys.settings]
    if clash:
        raise FieldError(f"{where}.wind", f"give it or physics.settings.{clash[0]}, not both")
    wind = {"wind_speed_6m_m_s": entry.wind.speed_m_s, "wind_from_deg": entry.wind.from_deg}
    settings = {**phys.settings, **wind}
    return PhysicsSpec(preset="realistic", settings=settings)


def _label(entry: ScenarioEntrySpec, spec: StudySpec, phys: PhysicsSpec) -> str:
    mission = entry.mission if entry.mission is not None else spec.mission
    name = mission if isinstance(mission, str) else "custom"
    parts = [name, phys.preset]
    if entry.wind is not None:
        parts.append(f"wind {entry.wind.speed_m_s:g} m/s from {entry.wind.from_deg:g} deg")
    parts.append(f"turbulence {entry.turbulence}" if entry.turbulence else "study turbulence")
    return " | ".join(parts)


def _entries(
    spec: StudySpec, listed: _ScenarioList, where: str, session: Session | None
) -> list[dict[str, Any]]:
    out = []
    form = "entries" if listed.entries is not None else "generate"
    for i, entry in enumerate(listed.expanded()):
        at = f"{where}.entries.{i}" if form == "entries" else f"{where}.generate"
        phys = _physics(entry, spec, at)
        update: dict[str, Any] = {
            "physics": phys, "turbulence": _turbulence(spec, entry.turbulence), "scenarios": None
        }
        if entry.mission is not None:
            update["mission"] = entry.mission
        try:
            scenario = build_scenario(spec.model_copy(update=update), session)
        except FieldError as exc:
            field = exc.field if form == "entries" or not exc.field.startswith("mission") else "missions"
            raise FieldError(field, exc.reason).within(at) from None
        seeds = list(entry.seeds) if entry.seeds is not None else [int(spec.seed)]
        out.append({"scenario": scenario, "seeds": seeds, "label": _label(entry, spec, phys)})
    return out


def build_scenario_set(spec: StudySpec, session: Session | None = None) -> dict[str, Any] | None:
    """The stored scenario set of a spec (module docstring), or None without ``scenarios``.

    Raises:
        FieldError: naming the entry's field (``scenarios.entries.<i>.mission``, ``.wind``,
            ``.physics.settings.<key>``) or the generator's (``scenarios.generate.missions``).
    """
    sc = spec.scenarios
    if sc is None:
        return None
    from sim.scenario_set import ScenarioSet

    risk = sc.risk()
    crn = sc.common_random_numbers

    def as_set(listed: _ScenarioList, where: str) -> dict[str, Any]:
        d = {"entries": _entries(spec, listed, where, session), "risk": risk, "common_random_numbers": crn}
        return ScenarioSet.from_dict(d).to_dict()  # the simulator's own checks and canonical form

    train = as_set(sc, "scenarios")
    heldout = as_set(sc.heldout, "scenarios.heldout") if sc.heldout is not None else None
    return {"train": train, "heldout": heldout}


def names_stored_mission(spec: StudySpec) -> bool:
    """Whether some entry of the spec's sets names a mission that is not packaged (a stored one,
    which only the database can resolve; ``hushtune tune`` checks the rest offline)."""
    from sim.missions import MISSION_NAMES

    sc = spec.scenarios
    if sc is None:
        return False
    lists = [sc] + ([sc.heldout] if sc.heldout is not None else [])
    return any(
        isinstance(e.mission, str) and e.mission not in MISSION_NAMES for lst in lists for e in lst.expanded()
    )


def payload(stored: dict[str, Any]) -> dict[str, Any]:
    """What the executors get with every trial of a scenario-set study (the training set only)."""
    return {SET_KEY: stored["train"]}


def heldout_payload(stored: dict[str, Any]) -> dict[str, Any] | None:
    """What the executors get once, for the best gains, after the study ended (None: no held-out set)."""
    held = stored.get("heldout")
    return None if held is None else {SET_KEY: held}


def set_key(stored: dict[str, Any]) -> str:
    """The sha256 key of the training set (what the evaluation cache keys on)."""
    from sim.scenario_set import ScenarioSet

    return ScenarioSet.from_dict(stored["train"]).key()


def seed_matters(stored: dict[str, Any]) -> bool:
    """Whether a trial's own seed changes its result (no common random numbers, some gusts)."""
    from sim.scenario_set import ScenarioSet

    return ScenarioSet.from_dict(stored["train"]).seed_matters


def labels(stored_set: dict[str, Any]) -> list[str]:
    """The label of each scenario (entry label, seed) of a stored set, in the order of results."""
    return [f"{e['label']} | seed {s}" for e in stored_set["entries"] for s in e["seeds"]]


HELDOUT_CVAR_ALPHA = 0.9
"""The CVaR level of the held-out summary (``cvar90``)."""


def summary(costs: list[float]) -> dict[str, float]:
    """``{"mean", "cvar90", "worst", "n"}`` of a sample of scenario costs (``sim.risk``)."""
    from sim.risk import Risk, aggregate

    return {
        "mean": aggregate(costs, Risk("mean")),
        "cvar90": aggregate(costs, Risk("cvar", alpha=HELDOUT_CVAR_ALPHA)),
        "worst": aggregate(costs, Risk("worst")),
        "n": float(len(costs)),
    }


def heldout_record(
    trial_id: int, number: int, gains: list[float], result: dict[str, Any] | None, error: str
) -> dict[str, Any]:
    """What ``studies.heldout`` holds: the best trial, its gains, and the held-out result or error.

    ``evaluation`` is the set's aggregate result (``sim.scenario_set.evaluate_set``: ``cost`` by the
    study's aggregate, ``scenarios`` per scenario); ``summary`` gives mean, CVaR at 0.9 and worst of
    the per-scenario costs whatever the study's aggregate.
    """
    out: dict[str, Any] = {"trial_id": int(trial_id), "trial_number": int(number), "gains": list(gains)}
    if result is None:
        out["error"] = str(error)[:4000]
        return out
    out["evaluation"] = result
    costs = [float(r["cost"]) for r in result.get("scenarios", [])]
    out["summary"] = summary(costs or [float(result["cost"])])
    return out
