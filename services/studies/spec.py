"""`StudySpec`: what a user asks for when submitting a study (validated, with caps).

The minimal spec is ``{"name": "demo", "algorithm": "gwo", "mission":
"training_composite", "warm_start": "manual", "budget": {"max_evaluations": 30}}``;
everything else has a default. The spec is stored verbatim (``model_dump``)
in ``studies.spec``; the resolved ``Scenario`` is stored beside it.

Fields:
- ``algorithm`` / ``settings``: one of ``ALGORITHMS`` and its settings
  (``services.optimizers``; unknown settings are rejected there).
- ``search_box``: ``"bounded"`` (paper cases 2-3, default), ``"wide"`` (case 1),
  or ``{"lower": [15], "upper": [15], "log": bool | [15]}``.
- ``warm_start``: ``"manual"`` (default), ``"manual-damped"``, ``"companion-gwo"``,
  ``"ziegler-nichols"`` (the automated procedure, ``services.baseline``),
  ``{"controller": id-or-name}`` (a stored controller), 15 numbers, or ``null``.
- ``mission``: a mission name (packaged or stored) or a list of waypoints.
- ``turbulence``: ``{"enabled": bool, "seeding": "common" | "per_trial",
  "settings": {...}}`` (settings are ``sim.params.TurbulenceSettings`` fields).
- ``cost_weights``: ``{term: weight}`` overrides of ``sim.params.CostWeights``.
- ``budget``: at least one of ``max_evaluations``, ``max_active_seconds``
  (active wall time summed across restarts) and ``target_cost``.
- ``seed``, ``batch_size`` (candidates asked per generation; default: the
  algorithm's population, else 8).
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from hushtune.errors import FieldError
from hushtune.names import (
    ALGORITHMS,
    MAX_ALTITUDE_M,
    MAX_COORDINATE_M,
    MAX_CRUISE_SPEED_M_S,
    MAX_WAYPOINTS,
    N_GAINS,
    TERM_NAMES,
)

MAX_EVALUATIONS = 1_000_000
MAX_ACTIVE_SECONDS = 30 * 86_400.0
MAX_BATCH_SIZE = 1024
MAX_GAIN = 1e6
MAX_SETTINGS_ITEMS = 64
POPULATION_ALGORITHMS = ("ga", "pso", "gwo", "cmaes")
DEFAULT_POPULATION = 30
DEFAULT_BATCH = 8
NAMED_WARM_STARTS = ("manual", "manual-damped", "companion-gwo", "ziegler-nichols")

_Name = Annotated[str, Field(min_length=1, max_length=200)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


def _finite(value: float, field: str, lo: float | None = None, hi: float | None = None) -> float:
    if not math.isfinite(value):
        raise ValueError(f"{field} must be finite")
    if lo is not None and value < lo:
        raise ValueError(f"{field} must be >= {lo:g}")
    if hi is not None and value > hi:
        raise ValueError(f"{field} must be <= {hi:g}")
    return value


class SearchBox(_Strict):
    """An explicit box: 15 lower and upper bounds, optionally log-scaled per gain."""

    lower: list[float] = Field(min_length=N_GAINS, max_length=N_GAINS)
    upper: list[float] = Field(min_length=N_GAINS, max_length=N_GAINS)
    log: bool | list[bool] = False

    @model_validator(mode="after")
    def _check(self) -> SearchBox:
        for i, (lo, hi) in enumerate(zip(self.lower, self.upper, strict=True)):
            _finite(lo, f"lower[{i}]", -MAX_GAIN, MAX_GAIN)
            _finite(hi, f"upper[{i}]", -MAX_GAIN, MAX_GAIN)
            if lo >= hi:
                raise ValueError(f"lower[{i}] ({lo:g}) must be < upper[{i}] ({hi:g})")
        if isinstance(self.log, list) and len(self.log) != N_GAINS:
            raise ValueError(f"log must be a bool or {N_GAINS} bools")
        return self


class ControllerRef(_Strict):
    """Warm start from a stored controller, by id or name."""

    controller: int | _Name


class WaypointSpec(_Strict):
    """One waypoint [m] with an optional cruise speed [m/s] (null: the vehicle limit)."""

    x: float
    y: float
    z: float
    cruise_speed_m_s: float | None = None

    @model_validator(mode="after")
    def _check(self) -> WaypointSpec:
        _finite(self.x, "x", -MAX_COORDINATE_M, MAX_COORDINATE_M)
        _finite(self.y, "y", -MAX_COORDINATE_M, MAX_COORDINATE_M)
        _finite(self.z, "z", 0.0, MAX_ALTITUDE_M)
        if self.cruise_speed_m_s is not None:
            _finite(self.cruise_speed_m_s, "cruise_speed_m_s", 0.1, MAX_CRUISE_SPEED_M_S)
        return self


class TurbulenceSpec(_Strict):
    """Dryden turbulence: on/off, its settings, and how trial seeds are chosen.

    ``seeding="common"`` flies every candidate through the same gust realization
    (common random numbers: a fair comparison); ``"per_trial"`` gives each trial
    its own seed derived from the study seed and the trial number.
    """

    enabled: bool = False
    # NOTE: the values of ``hushtune.names.Seeding``, spelled as a literal so the OpenAPI schema
    # of StudySpec stays as published (an enum would become a separate component).
    seeding: Literal["common", "per_trial"] = "common"
    settings: dict[str, float | int | bool] = Field(default_factory=dict, max_length=MAX_SETTINGS_ITEMS)


class Budget(_Strict):
    """When a study stops: at least one limit must be given."""

    max_evaluations: int | None = Field(None, ge=1, le=MAX_EVALUATIONS)
    max_active_seconds: float | None = Field(None, gt=0, le=MAX_ACTIVE_SECONDS)
    target_cost: float | None = None

    @model_validator(mode="after")
    def _at_least_one(self) -> Budget:
        if self.max_evaluations is None and self.max_active_seconds is None and self.target_cost is None:
            raise ValueError("give at least one of max_evaluations, max_active_seconds, target_cost")
        if self.target_cost is not None:
            _finite(self.target_cost, "target_cost")
        if self.max_active_seconds is not None:
            _finite(self.max_active_seconds, "max_active_seconds")
        return self


class StudySpec(_Strict):
    """A study as submitted (see the module docstring for every field)."""

    name: _Name
    algorithm: str
    settings: dict[str, Any] = Field(default_factory=dict, max_length=MAX_SETTINGS_ITEMS)
    search_box: Literal["bounded", "wide"] | SearchBox = "bounded"
    warm_start: str | ControllerRef | list[float] | None = "manual"
    mission: _Name | list[WaypointSpec] = "training_composite"
    turbulence: TurbulenceSpec = Field(default_factory=TurbulenceSpec)
    cost_weights: dict[str, float] | None = None
    budget: Budget
    seed: int = Field(0, ge=0, le=2**32 - 1)
    batch_size: int | None = Field(None, ge=1, le=MAX_BATCH_SIZE)
    failure_penalty: float = Field(1e6, gt=0, le=1e12)
    campaign_id: int | None = None

    @field_validator("algorithm")
    @classmethod
    def _known_algorithm(cls, value: str) -> str:
        if value not in ALGORITHMS:
            raise ValueError(f"unknown algorithm {value!r}; choose one of {', '.join(ALGORITHMS)}")
        return value

    @field_validator("settings")
    @classmethod
    def _json_settings(cls, value: dict[str, Any]) -> dict[str, Any]:
        for key, v in value.items():
            if not isinstance(v, str | int | float | bool | None):
                raise ValueError(f"settings.{key} must be a number, string, boolean or null")
            if isinstance(v, float) and not math.isfinite(v):
                raise ValueError(f"settings.{key} must be finite")
            if isinstance(v, str) and len(v) > 200:
                raise ValueError(f"settings.{key} is longer than 200 characters")
        return value

    @field_validator("warm_start")
    @classmethod
    def _check_warm_start(cls, value: Any) -> Any:
        if isinstance(value, str) and value not in NAMED_WARM_STARTS:
            raise ValueError(
                f"unknown warm start {value!r}; use one of {', '.join(NAMED_WARM_STARTS)}, "
                f'{{"controller": id}}, {N_GAINS} numbers or null'
            )
        if isinstance(value, list):
            if len(value) != N_GAINS:
                raise ValueError(f"a warm start vector needs exactly {N_GAINS} gains, got {len(value)}")
            for i, g in enumerate(value):
                _finite(g, f"warm_start[{i}]", 0.0, MAX_GAIN)
        return value

    @field_validator("mission")
    @classmethod
    def _check_mission(cls, value: Any) -> Any:
        if isinstance(value, list) and not 1 <= len(value) <= MAX_WAYPOINTS:
            raise ValueError(f"a mission needs 1 to {MAX_WAYPOINTS} waypoints, got {len(value)}")
        return value

    @field_validator("cost_weights")
    @classmethod
    def _check_weights(cls, value: dict[str, float] | None) -> dict[str, float] | None:
        if value is None:
            return None
        for key, w in value.items():
            if key not in TERM_NAMES:
                raise ValueError(f"unknown cost term {key!r}; terms are {', '.join(TERM_NAMES)}")
            _finite(w, f"cost_weights.{key}", 0.0, 1e9)
        return value

    @property
    def effective_batch_size(self) -> int:
        """Candidates asked per generation (explicit, else the population, else 8)."""
        if self.batch_size is not None:
            return self.batch_size
        if self.algorithm in POPULATION_ALGORITHMS:
            pop = self.settings.get("population") or self.settings.get("swarm") or DEFAULT_POPULATION
            return int(min(max(int(pop), 1), MAX_BATCH_SIZE))
        return DEFAULT_BATCH

    def optimizer_spec(self) -> dict[str, Any]:
        """The ``{"algorithm", "settings"}`` dict of ``services.optimizers.make_optimizer``.

        ``planned_evaluations`` is filled from the evaluation budget unless given,
        so budget-aware schedules (GWO's ``a``) end on time.
        """
        settings = dict(self.settings)
        if "planned_evaluations" not in settings and self.budget.max_evaluations is not None:
            settings["planned_evaluations"] = self.budget.max_evaluations
        return {"algorithm": self.algorithm, "settings": settings}

    def bounds(self) -> Any:
        """The search box in the form ``services.optimizers.parse_bounds`` accepts."""
        if isinstance(self.search_box, str):
            return self.search_box
        return {"lower": self.search_box.lower, "upper": self.search_box.upper, "log": self.search_box.log}


_UNION_MODELS = {"ControllerRef", "SearchBox", "WaypointSpec"}
_TYPE_HINTS = {
    "mission": "must be a mission name or a list of waypoints {x, y, z, cruise_speed_m_s}",
    "warm_start": f'must be a name, {{"controller": id}}, {N_GAINS} numbers or null',
    "search_box": 'must be "bounded", "wide" or {"lower": [...], "upper": [...]}',
}


def _generic(err: Any, head: str) -> bool:
    """A type/literal error of one alternative of a union field (said better by another error)."""
    return head in _TYPE_HINTS and (err["type"].endswith("_type") or err["type"] == "literal_error")


def _field_errors(errors: list[Any]) -> list[FieldError]:
    """One :class:`FieldError` per pydantic error, named by its dotted path, without repeats.

    A union field (mission, warm_start, search_box) reports one error per alternative; its
    "is not a string/list" type errors are dropped when a more specific one exists, else they
    become one readable hint.
    """
    specific: dict[str, int] = {}
    for err in errors:
        head = str(err["loc"][0]) if err["loc"] else ""
        specific[head] = specific.get(head, 0) + (not _generic(err, head))
    out: list[FieldError] = []
    seen: set[tuple[str, str]] = set()
    for err in errors:
        head = str(err["loc"][0]) if err["loc"] else ""
        if _generic(err, head):
            if specific[head]:
                continue
            field, reason = head, _TYPE_HINTS.get(head, "has the wrong type")
        else:
            field = ".".join(str(p) for p in err["loc"] if "[" not in str(p) and str(p) not in _UNION_MODELS)
            reason = err["msg"].removeprefix("Value error, ")
        if (field, reason) not in seen:
            seen.add((field, reason))
            out.append(FieldError(field, reason))
    return out


def parse_spec(data: Any) -> StudySpec:
    """Validate ``data`` as a `StudySpec`.

    Raises:
        FieldError: for the first invalid field (e.g. ``budget.max_evaluations``); its reason
            lists the other invalid fields too, on the same line.
    """
    from pydantic import ValidationError

    if isinstance(data, StudySpec):
        return data
    try:
        return StudySpec.model_validate(data)
    except ValidationError as exc:
        found = _field_errors(list(exc.errors()))
        if not found:
            raise FieldError("", str(exc).splitlines()[0]) from None
        first, rest = found[0], found[1:]
        reason = "; ".join([first.reason, *(str(e) for e in rest)])
        raise FieldError(first.field, reason) from None
