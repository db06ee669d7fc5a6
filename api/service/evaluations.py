"""Controller evaluations: create (queued for the runner), read, trace and noise map.

An evaluation is one row per request: its scenario, the seeds (in `indicators["seeds"]`), the mean
over seeds of every cost term and metric in the shared columns, each seed's cost in
`indicators["per_seed"]`, and the mean SPL at the receivers (from the first seed's noise map).
Traces and maps are recomputed on demand from (gains, scenario, seed): the simulator is
deterministic, so they are exactly the flight that was scored, and a small cache keeps them cheap.
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from typing import Any

import numpy as np
from sqlalchemy import func, select

from api.deps import Principal
from api.errors import Conflict, NotFound, Unprocessable
from api.schemas.evaluations import (
    EvaluationCreate,
    EvaluationIndicators,
    EvaluationLinks,
    EvaluationPublic,
    NoiseMapPublic,
    SeedResult,
    TracePublic,
)
from services.store.db import Store
from services.store.models import TERM_NAMES, Controller, ControllerEvaluation

_TRACES: OrderedDict[tuple[Any, ...], Any] = OrderedDict()
_MAPS: OrderedDict[tuple[Any, ...], Any] = OrderedDict()
_TRACE_LOCK = threading.Lock()
_TRACE_CACHE = 8


def _scenario_for(body: EvaluationCreate, session: Any) -> dict[str, Any]:
    """Build the Scenario dict with the study service's resolver (same validation as studies)."""
    from services.studies.resolve import build_scenario
    from services.studies.spec import StudySpec

    stand_in = StudySpec(
        name="evaluation",
        algorithm="random",
        mission=body.mission,
        turbulence=body.turbulence,
        cost_weights=body.cost_weights,
        budget={"max_evaluations": 1},
    )
    return build_scenario(stand_in, session)


def create_evaluation(
    store: Store, controller_id: int, body: EvaluationCreate, owner: Principal
) -> ControllerEvaluation:
    """Queue an evaluation of a controller.

    Raises:
        NotFound: no such controller.
        Unprocessable: the mission or turbulence settings do not resolve.
    """
    from services.studies.resolve import scenario_key

    with store.transaction(write=True) as session:
        if session.get(Controller, controller_id) is None:
            raise NotFound(f"controller {controller_id} not found")
        # A bad mission or turbulence setting raises hushtune.errors.FieldError (422 naming it).
        scenario = _scenario_for(body, session)
        key = scenario_key(scenario)
        mission_name = body.mission if isinstance(body.mission, str) else "custom"
        row = ControllerEvaluation(
            controller_id=controller_id,
            scenario=scenario,
            scenario_key=key,
            seed=body.seeds[0],
            status="queued",
            indicators={
                "seeds": list(body.seeds),
                "mission": mission_name,
                "turbulence": body.turbulence.enabled,
            },
            owner_key_id=owner.key_id,
        )
        session.add(row)
        session.flush()
        return row


def get_evaluation(store: Store, evaluation_id: int) -> tuple[ControllerEvaluation, list[float]]:
    """An evaluation and its controller's gains.

    Raises:
        NotFound: no such evaluation.
    """
    with store.transaction() as session:
        row = session.get(ControllerEvaluation, evaluation_id)
        if row is None:
            raise NotFound(f"evaluation {evaluation_id} not found")
        gains = session.scalar(select(Controller.gains).where(Controller.id == row.controller_id))
    return row, list(gains or [])


def list_evaluations(
    store: Store, controller_id: int, limit: int, offset: int
) -> tuple[list[ControllerEvaluation], int]:
    with store.transaction() as session:
        if session.get(Controller, controller_id) is None:
            raise NotFound(f"controller {controller_id} not found")
        where = [ControllerEvaluation.controller_id == controller_id]
        count = session.scalar(select(func.count()).select_from(ControllerEvaluation).where(*where)) or 0
        rows = list(
            session.scalars(
                select(ControllerEvaluation)
                .where(*where)
                .order_by(ControllerEvaluation.id.desc())
                .limit(limit)
                .offset(offset)
            )
        )
    return rows, int(count)


def _finite(v: Any) -> float | None:
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def evaluation_public(row: ControllerEvaluation) -> EvaluationPublic:
    ind = row.indicators or {}
    base = f"/api/v1/evaluations/{row.id}"
    return EvaluationPublic(
        id=row.id,
        controller_id=row.controller_id,
        status=row.status,
        mission=str(ind.get("mission", "custom")),
        turbulence=bool(ind.get("turbulence", False)),
        seeds=[int(s) for s in ind.get("seeds", [row.seed])],
        scenario_key=row.scenario_key,
        cost=_finite(row.cost),
        terms={t: _finite(getattr(row, t)) for t in TERM_NAMES},
        indicators=EvaluationIndicators(
            mission_time_s=_finite(row.mission_time_s),
            mean_power_w=_finite(row.mean_power_w),
            mean_swl_db=_finite(row.mean_swl_db),
            mean_spl_receivers_db=_finite(ind.get("mean_spl_receivers_db")),
            waypoints_reached=_finite(ind.get("mean_waypoints_reached", row.waypoints_reached)),
            n_waypoints=row.n_waypoints,
            final_distance_m=_finite(row.final_distance_m),
        ),
        per_seed=[
            SeedResult(seed=int(p["seed"]), cost=float(p["cost"]), abort_reason=p.get("abort_reason"))
            for p in ind.get("per_seed", [])
        ],
        error=row.error,
        owner_key_id=row.owner_key_id,
        created_at=row.created_at,
        completed_at=row.completed_at,
        links=EvaluationLinks(self=base, trace=f"{base}/trace", noise_map=f"{base}/noise-map"),
    )


def flight_trace(row: ControllerEvaluation, gains: list[float], seed: int) -> Any:
    """`sim.engine.simulate_trace` of the evaluated flight, cached per (evaluation, seed)."""
    # The inputs themselves are in the key: a reused id (SQLite) can never return another flight.
    key = (row.id, int(seed), row.scenario_key, tuple(float(g) for g in gains))
    with _TRACE_LOCK:
        if key in _TRACES:
            _TRACES.move_to_end(key)
            return _TRACES[key]
    from sim.engine import simulate_trace
    from sim.params import Scenario

    trace = simulate_trace(np.asarray(gains, dtype=float), Scenario.from_dict(row.scenario), int(seed))
    with _TRACE_LOCK:
        _TRACES[key] = trace
        while len(_TRACES) > _TRACE_CACHE:
            _TRACES.popitem(last=False)
    return trace


def _seed_of(row: ControllerEvaluation, seed: int | None) -> int:
    seeds = [int(s) for s in (row.indicators or {}).get("seeds", [row.seed])]
    if seed is None:
        return seeds[0]
    if seed not in seeds:
        raise Unprocessable(
            f"seed {seed} was not flown; choose one of {seeds}", field="seed", location="query"
        )
    return seed


def _col(a: Any, idx: np.ndarray) -> list:
    arr = np.asarray(a)[idx]
    arr = np.where(np.isfinite(arr), arr, 0.0) if arr.dtype.kind == "f" else arr
    return arr.tolist()


def trace_of(store: Store, evaluation_id: int, points: int, seed: int | None) -> TracePublic:
    """The downsampled time series of an evaluated flight (every k-th control step).

    Raises:
        NotFound: no such evaluation.
        Conflict: the evaluation has not completed.
    """
    row, gains = get_evaluation(store, evaluation_id)
    if row.status != "complete":
        raise Conflict(f"evaluation {evaluation_id} is {row.status}; its trace is available once complete")
    s = _seed_of(row, seed)
    tr = flight_trace(row, gains, s)
    n = len(tr.t)
    stride = max(1, math.ceil(n / points))
    idx = np.arange(0, n, stride)
    if n and idx[-1] != n - 1:
        idx = np.append(idx, n - 1)
    wps = [
        [float(w["x"]), float(w["y"]), float(w["z"])]
        for w in row.scenario.get("mission", {}).get("waypoints", [])
    ]
    step = float(tr.t[1] - tr.t[0]) * stride if n > 1 else 0.0
    return TracePublic(
        evaluation_id=evaluation_id,
        seed=s,
        points=len(idx),
        step_s=step,
        t=_col(tr.t, idx),
        position=_col(tr.position, idx),
        velocity=_col(tr.velocity, idx),
        euler=_col(tr.euler, idx),
        rpm=_col(tr.rpm, idx),
        thrust=_col(tr.thrust, idx),
        power=_col(tr.power, idx),
        swl_db=_col(tr.swl_db, idx),
        waypoint_index=[int(v) for v in np.asarray(tr.waypoint_index)[idx]],
        waypoints=wps,
    )


def compute_noise_map(row: ControllerEvaluation, gains: list[float], seed: int) -> Any:
    """`sim.acoustics.noise_map.ground_noise_map` of the flight with the scenario's noise settings.

    Cached per (evaluation, seed) like the trace: both are functions of stored, immutable inputs.
    """
    # The inputs themselves are in the key: a reused id (SQLite) can never return another flight.
    key = (row.id, int(seed), row.scenario_key, tuple(float(g) for g in gains))
    with _TRACE_LOCK:
        if key in _MAPS:
            _MAPS.move_to_end(key)
            return _MAPS[key]
    from sim.acoustics.noise_map import ground_noise_map
    from sim.params import Scenario

    tr = flight_trace(row, gains, seed)
    nm = ground_noise_map(tr, Scenario.from_dict(row.scenario).noise)
    with _TRACE_LOCK:
        _MAPS[key] = nm
        while len(_MAPS) > _TRACE_CACHE:
            _MAPS.popitem(last=False)
    return nm


def _grid(a: Any) -> list[list[float | None]]:
    """A `[ix, iy]` map as rows over y (`[iy][ix]`, the layout of a heatmap), NaN as null."""
    arr = np.asarray(a, dtype=float).T
    return [[float(v) if math.isfinite(v) else None for v in r] for r in arr]


def receivers_spl(noise_map: Any) -> float | None:
    """The mean SPL at receivers of a `NoiseMap` (paper Table 7)."""
    return _finite(noise_map.mean_spl_db)


def noise_map_of(store: Store, evaluation_id: int, seed: int | None) -> NoiseMapPublic:
    """The ground noise map of an evaluated flight.

    Raises:
        NotFound: no such evaluation.
        Conflict: the evaluation has not completed.
    """
    row, gains = get_evaluation(store, evaluation_id)
    if row.status != "complete":
        raise Conflict(
            f"evaluation {evaluation_id} is {row.status}; its noise map is available once complete"
        )
    s = _seed_of(row, seed)
    nm = compute_noise_map(row, gains, s)
    return NoiseMapPublic(
        evaluation_id=evaluation_id,
        seed=s,
        x=[float(v) for v in np.asarray(nm.x_m)],
        y=[float(v) for v in np.asarray(nm.y_m)],
        spl_avg_db=_grid(nm.leq_db),
        spl_max_db=_grid(nm.lmax_db),
        spl_avg_dba=_grid(nm.leq_dba),
        spl_max_dba=_grid(nm.lmax_dba),
        mean_spl_receivers_db=receivers_spl(nm),
    )
