"""Trials -> public schemas: the full record, and listing rows holding only the asked fields."""

from __future__ import annotations

from typing import Any

from api.schemas.trials import TRIAL_ROW_FIELDS, TrialPublic, TrialRow, TrialTimings
from hushtune.errors import FieldError
from hushtune.names import METRIC_NAMES, TERM_NAMES
from services.gains import named as to_named

DEFAULT_FIELDS = ("id", "number", "generation", "status", "cost", "completed_at")


def terms_of(row: Any) -> dict[str, float | None]:
    return {t: getattr(row, t) for t in TERM_NAMES}


def indicators_of(row: Any) -> dict[str, float | int | None]:
    return {m: getattr(row, m) for m in METRIC_NAMES}


def parse_fields(text: str | None) -> tuple[str, ...]:
    """`"number,cost"` -> `("number", "cost")`; None -> the default fields.

    Raises:
        FieldError: naming `fields` and the unknown names.
    """
    if text is None or not text.strip():
        return DEFAULT_FIELDS
    fields = tuple(dict.fromkeys(f.strip() for f in text.split(",") if f.strip()))
    unknown = [f for f in fields if f not in TRIAL_ROW_FIELDS]
    if unknown:
        raise FieldError(
            "fields", f"unknown field(s) {', '.join(unknown)}; choose from {', '.join(TRIAL_ROW_FIELDS)}"
        )
    return fields or DEFAULT_FIELDS


def trial_row(row: Any, fields: tuple[str, ...]) -> TrialRow:
    """A listing row with exactly `fields` set (the others stay unset, so they are left out)."""
    item: dict[str, Any] = {}
    for f in fields:
        if f == "terms":
            item[f] = terms_of(row)
        elif f == "indicators":
            item[f] = indicators_of(row)
        elif f == "gains":
            item[f] = to_named(row.gains)
        else:
            item[f] = getattr(row, f)
    return TrialRow(**item)


def trial_public(trial: Any) -> TrialPublic:
    return TrialPublic(
        id=trial.id,
        study_id=trial.study_id,
        number=trial.number,
        generation=trial.generation,
        status=trial.status,
        seed=trial.seed,
        gains=to_named(trial.gains),
        cost=trial.cost,
        terms=terms_of(trial),
        raw_terms=trial.raw_terms,
        indicators=indicators_of(trial),
        abort_reason=trial.abort_reason,
        error=trial.error,
        attempts=trial.attempts,
        worker=trial.worker,
        cached_from=trial.cached_from,
        timings=TrialTimings(
            created_at=trial.created_at,
            dispatched_at=trial.dispatched_at,
            completed_at=trial.completed_at,
            deadline_at=trial.deadline_at,
            evaluation_s=trial.eval_wall_time_s,
            elapsed_s=trial.elapsed_s,
        ),
    )
