"""StudySpec: the minimal body works, caps hold, and messages name the field."""

from __future__ import annotations

import pytest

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
    with pytest.raises(ValueError) as info:
        parse_spec({**MINIMAL, **change})
    message = str(info.value)
    assert message.startswith(field) or f"; {field}" in message, message
    assert "\n" not in message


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
