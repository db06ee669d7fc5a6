"""Controller evaluations (``services.jobs`` views) as public schemas."""

from __future__ import annotations

from dataclasses import asdict

from api.schemas.evaluations import EvaluationIndicators, EvaluationLinks, EvaluationPublic, SeedResult
from services.jobs.queries import EvaluationView


def evaluation(view: EvaluationView) -> EvaluationPublic:
    """The public schema of a stored evaluation, with the links to its trace and noise map."""
    base = f"/api/v1/evaluations/{view.id}"
    return EvaluationPublic(
        id=view.id,
        controller_id=view.controller_id,
        status=view.status,
        mission=view.mission,
        turbulence=view.turbulence,
        seeds=view.seeds,
        scenario_key=view.scenario_key,
        cost=view.cost,
        terms=view.terms,
        indicators=EvaluationIndicators(
            mission_time_s=view.mission_time_s,
            mean_power_w=view.mean_power_w,
            mean_swl_db=view.mean_swl_db,
            mean_spl_receivers_db=view.mean_spl_receivers_db,
            waypoints_reached=view.waypoints_reached,
            n_waypoints=view.n_waypoints,
            final_distance_m=view.final_distance_m,
        ),
        per_seed=[SeedResult(**asdict(p)) for p in view.per_seed],
        error=view.error,
        owner_key_id=view.owner_key_id,
        created_at=view.created_at,
        completed_at=view.completed_at,
        links=EvaluationLinks(self=base, trace=f"{base}/trace", noise_map=f"{base}/noise-map"),
    )
