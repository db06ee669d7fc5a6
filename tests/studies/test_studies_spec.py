"""StudySpec: the minimal body works, caps hold, and messages name the field."""

from __future__ import annotations

import pytest

from hushtune.errors import FieldError
from services.studies.spec import MAX_BATCH_SIZE, MAX_EVALUATIONS, MAX_WAYPOINTS, parse_spec

MINIMAL = {
    "name": "demo",
    "algorithm": "gwo",
    "mission": "training_composite",
    "warm_start": "manual",
    "budget": {"max_evaluations": 30},
}


def test_waypoint_cap_is_enforced_at_the_cap() -> None:
    wp = {"x": 1.0, "y": 1.0, "z": 5.0}
    base = {"name": "w", "algorithm": "gwo", "budget": {"max_evaluations": 30}}
    parse_spec({**base, "mission": [wp] * MAX_WAYPOINTS})
    with pytest.raises(ValueError, match="waypoints"):
        parse_spec({**base, "mission": [wp] * (MAX_WAYPOINTS + 1)})


def test_minimal_spec_gets_defaults() -> None:
    spec = parse_spec(MINIMAL)
    assert spec.search_box == "bounded" and spec.seed == 0 and not spec.turbulence.enabled
    assert spec.effective_batch_size == 30  # GWO's population of 30 wolves (paper)
    assert spec.optimizer_spec() == {"algorithm": "gwo", "settings": {"planned_evaluations": 30}}
    assert parse_spec(spec.model_dump(mode="json")) == spec  # stored and reloaded unchanged


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"algorithm": "adam"}, "algorithm"),
        ({"budget": {}}, "budget"),
        ({"budget": {"max_evaluations": 0}}, "budget.max_evaluations"),
        ({"budget": {"max_evaluations": MAX_EVALUATIONS + 1}}, "budget.max_evaluations"),
        ({"budget": {"max_active_seconds": -1}}, "budget.max_active_seconds"),
        ({"batch_size": MAX_BATCH_SIZE + 1}, "batch_size"),
        ({"warm_start": [1.0] * 14}, "warm_start"),
        ({"warm_start": "magic"}, "warm_start"),
        ({"mission": [{"x": 0, "y": 0, "z": -1}]}, "mission.0"),
        ({"mission": [{"x": 0, "y": 0, "z": 1}] * (MAX_WAYPOINTS + 1)}, "mission"),
        ({"mission": 42}, "mission"),
        ({"search_box": {"lower": [1.0] * 15, "upper": [0.5] * 15}}, "search_box"),
        ({"cost_weights": {"loudness": 1.0}}, "cost_weights"),
        ({"seed": -1}, "seed"),
        ({"surprise": 1}, "surprise"),
    ],
)
def test_bad_specs_name_the_field(change: dict, field: str) -> None:
    with pytest.raises(FieldError) as info:
        parse_spec({**MINIMAL, **change})
    assert info.value.field.startswith(field), info.value.field
    assert info.value.reason and str(info.value).startswith(info.value.field)
    assert "\n" not in str(info.value)
    assert isinstance(info.value, ValueError)  # callers guarding against bad values still work


def test_every_bad_field_is_reported_on_one_line() -> None:
    with pytest.raises(FieldError) as info:
        parse_spec({**MINIMAL, "algorithm": "adam", "budget": {"max_evaluations": 0}})
    assert info.value.field == "algorithm"
    assert "budget.max_evaluations:" in info.value.reason and "\n" not in str(info.value)


def test_resolution_errors_carry_the_request_field_path() -> None:
    from services.studies.resolve import build_scenario, resolve_warm_start, sim_mission

    with pytest.raises(FieldError) as info:
        build_scenario(parse_spec({**MINIMAL, "mission": "atlantis"}))
    assert info.value.field == "mission" and "atlantis" in info.value.reason
    with pytest.raises(FieldError) as info:
        build_scenario(parse_spec({**MINIMAL, "turbulence": {"enabled": True, "settings": {"gusts": 3}}}))
    assert info.value.field == "turbulence.settings.gusts" and "w20_knots" in info.value.reason
    with pytest.raises(FieldError) as info:
        build_scenario(parse_spec({**MINIMAL, "turbulence": {"settings": {"enabled": True}}}))
    assert info.value.field == "turbulence.settings.enabled"
    # The simulator's own mission check raises a plain ValueError; it arrives named by the caller's field.
    with pytest.raises(FieldError) as info:
        sim_mission([{"x": 0, "y": 0, "z": 5, "speed": 3}], name="m", field="waypoints")
    assert info.value.field == "waypoints" and "speed" in info.value.reason
    with pytest.raises(FieldError) as info:
        resolve_warm_start(parse_spec({**MINIMAL, "warm_start": "ziegler-nichols"}))
    assert info.value.field == "warm_start"
    assert "hushtune baseline ziegler-nichols --save" in info.value.reason
    with pytest.raises(FieldError) as info:
        resolve_warm_start(parse_spec({**MINIMAL, "warm_start": {"controller": 3}}))
    assert info.value.field == "warm_start.controller"


def test_study_service_errors_belong_to_the_family() -> None:
    from hushtune.errors import ConflictError, HushtuneError, NotFoundError
    from services.studies.service import InvalidTransition, StudyNotFound, TooManyStudies

    assert issubclass(StudyNotFound, NotFoundError) and issubclass(InvalidTransition, ConflictError)
    assert issubclass(TooManyStudies, HushtuneError)


def test_population_sets_the_batch() -> None:
    assert parse_spec({**MINIMAL, "settings": {"population": 12}}).effective_batch_size == 12
    assert parse_spec({**MINIMAL, "algorithm": "bo"}).effective_batch_size == 8
    assert parse_spec({**MINIMAL, "batch_size": 5}).effective_batch_size == 5


def test_settings_read_the_environment_and_check_limits(monkeypatch: pytest.MonkeyPatch) -> None:
    from services.settings import Settings

    monkeypatch.setenv("HUSHTUNE_DATABASE_URL", "postgresql://u@db/h")
    monkeypatch.setenv("HUSHTUNE_EXECUTOR", "celery")
    s = Settings()
    assert s.database_url == "postgresql+psycopg://u@db/h" and s.executor == "celery"
    assert s.backend_url == s.broker_url
    with pytest.raises(ValueError, match="visibility_timeout_s"):
        Settings(batch_deadline_s=7200)
    with pytest.raises(ValueError, match="database_url"):
        Settings(database_url="mysql://x")


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"campaign_id": 2**63}, "campaign_id"),
        ({"campaign_id": 12_345_678_901}, "campaign_id"),
        ({"warm_start": {"controller": 2**31}}, "warm_start.controller"),
        ({"warm_start": {"controller": "a\x00b"}}, "warm_start.controller"),
        ({"name": "demo\x00"}, "name"),
        ({"name": "line\nbreak"}, "name"),
        ({"name": "x\ud800"}, "name"),
        ({"mission": "m" * 101}, "mission"),
        ({"settings": {"population": 10**9}}, "settings.population"),
        ({"settings": {"population": 2**64}}, "settings.population"),
        ({"settings": {"swarm": 40}}, "settings.swarm"),  # more than the 30 evaluations of the budget
        ({"settings": {"population": "many"}}, "settings.population"),
        ({"settings": {"nope": 1}}, "settings.nope"),
        ({"settings": {"mode": "\x1b[31m"}}, "settings.mode"),
        ({"algorithm": "bo", "settings": {"n_candidates": 10**9}}, "settings.n_candidates"),
        ({"algorithm": "sac", "settings": {"hidden": 10**6}}, "settings.hidden"),
        ({"algorithm": "gwo", "settings": {"wall_time_s": 1e300, "evaluations_per_second": 1e300}},
         "settings.wall_time_s"),
        ({"cost_weights": {"noise": -1.0}}, "cost_weights.noise"),
        ({"cost_weights": {"noise": float("nan")}}, "cost_weights.noise"),
        ({"cost_weights": {"loudness": 1.0}}, "cost_weights.loudness"),
    ],
)
def test_ranges_of_the_database_and_the_caps_are_checked_before_any_write(change: dict, field: str) -> None:
    """Each value past a column's range, a string no database stores, or a size past its cap."""
    with pytest.raises(FieldError) as info:
        parse_spec({**MINIMAL, **change})
    assert info.value.field == field, info.value
    assert "\n" not in str(info.value) and len(str(info.value)) < 400


def test_the_caps_themselves_are_accepted() -> None:
    from services.optimizers import MAX_POPULATION

    big = {**MINIMAL, "budget": {"max_evaluations": MAX_POPULATION}}
    capped = parse_spec({**big, "settings": {"population": MAX_POPULATION}})
    assert capped.effective_batch_size == MAX_POPULATION
    assert parse_spec({**MINIMAL, "settings": {"population": 30}}).effective_batch_size == 30
    assert parse_spec({**MINIMAL, "name": "ünïcode names äre fine ✓"}).name.endswith("✓")
    assert parse_spec({**MINIMAL, "warm_start": {"controller": 2**31 - 1}})


@pytest.mark.parametrize(
    ("settings", "field"),
    [
        # A floor of 0 ft makes L = h = 0, and the compiled kernel divides by it.
        ({"min_altitude_ft": 0.0}, "turbulence.settings.min_altitude_ft"),
        ({"min_altitude_ft": -5.0}, "turbulence.settings.min_altitude_ft"),
        ({"w20_knots": 1e9}, "turbulence.settings.w20_knots"),
        ({"w20_knots": True}, "turbulence.settings.w20_knots"),
        ({"min_airspeed_m_s": -1.0}, "turbulence.settings.min_airspeed_m_s"),
        ({"paper_thrust_augmentation": 3}, "turbulence.settings.paper_thrust_augmentation"),
        ({"gusts": 3}, "turbulence.settings.gusts"),
        ({"seed_mode": 1}, "turbulence.settings.seed_mode"),
    ],
)
def test_turbulence_outside_its_physical_range_is_refused_at_resolve(settings: dict, field: str) -> None:
    from services.studies.resolve import build_scenario

    spec = parse_spec({**MINIMAL, "turbulence": {"enabled": True, "settings": settings}})
    with pytest.raises(FieldError) as info:
        build_scenario(spec)
    assert info.value.field == field, info.value


def test_turbulence_range_edges_resolve() -> None:
    from services.studies.resolve import build_scenario

    edges = {"min_altitude_ft": 1.0, "w20_knots": 100.0, "min_airspeed_m_s": 0.0}
    scenario = build_scenario(parse_spec({**MINIMAL, "turbulence": {"enabled": True, "settings": edges}}))
    assert scenario["turbulence"]["min_altitude_ft"] == 1.0 and scenario["turbulence"]["w20_knots"] == 100.0
