"""Trials -> public schemas: the full record, listing rows holding only the asked fields, exports."""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Iterator
from typing import Any

from api.schemas.trials import TRIAL_ROW_FIELDS, TrialPublic, TrialRow, TrialTimings
from hushtune.errors import FieldError
from hushtune.names import GAIN_NAMES, METRIC_NAMES, TERM_NAMES
from services.gains import named as to_named
from services.store.db import Store
from services.store.queries import TrialFilter, iter_trials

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


def field_value(row: Any, field: str) -> Any:
    """One field of a listing row (``TRIAL_ROW_FIELDS``) read from the selected columns."""
    if field == "terms":
        return terms_of(row)
    if field == "indicators":
        return indicators_of(row)
    if field == "gains":
        return to_named(row.gains)
    if field == "evaluation_s":
        return row.eval_wall_time_s
    return getattr(row, field)


def trial_row(row: Any, fields: tuple[str, ...]) -> TrialRow:
    """A listing row with exactly `fields` set (the others stay unset, so they are left out)."""
    return TrialRow(**{f: field_value(row, f) for f in fields})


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


# --- exports ------------------------------------------------------------------------------------
EXPORT_FIELDS = (*(f for f in TRIAL_ROW_FIELDS if f not in ("id", "gains")), "gains")
"""The fields of an exported trial, in column order (the JSON export's keys)."""
_NESTED = {"terms": TERM_NAMES, "indicators": METRIC_NAMES, "gains": GAIN_NAMES}
EXPORT_COLUMNS: tuple[str, ...] = tuple(c for f in EXPORT_FIELDS for c in _NESTED.get(f, (f,)))
"""The CSV header: the fields with terms, indicators and the 15 gains (vector order) spread out."""
EXPORT_MEDIA = {"csv": "text/csv; charset=utf-8", "json": "application/json"}
_CHUNK = 1000  # rows per chunk sent


def export_record(row: Any) -> dict[str, Any]:
    """One trial as the JSON export holds it: every listing field but the id, nested objects by name."""
    out = {f: field_value(row, f) for f in EXPORT_FIELDS}
    if out["completed_at"] is not None:
        out["completed_at"] = out["completed_at"].isoformat()
    return out


def _csv_cells(record: dict[str, Any]) -> list[Any]:
    cells: list[Any] = []
    for f in EXPORT_FIELDS:
        if f in _NESTED:
            cells.extend(record[f][c] for c in _NESTED[f])
        else:
            cells.append(record[f])
    return cells


def export_chunks(store: Store, study_id: int, fmt: str, *, sort: str, filters: TrialFilter) -> Iterator[str]:
    """The export as text chunks of about a thousand trials, read in one transaction.

    CSV floats are written by ``repr`` (shortest round-trip form), so a parsed export equals the
    stored values exactly; an empty cell is a missing value.
    """
    with store.transaction() as session:
        rows = iter_trials(session, study_id, fields=EXPORT_FIELDS, sort=sort, filters=filters)
        if fmt == "csv":
            buf = io.StringIO()
            writer = csv.writer(buf, lineterminator="\n")
            writer.writerow(EXPORT_COLUMNS)
            for i, row in enumerate(rows, 1):
                writer.writerow(_csv_cells(export_record(row)))
                if i % _CHUNK == 0:
                    yield buf.getvalue()
                    buf.seek(0)
                    buf.truncate()
            yield buf.getvalue()
            return
        parts: list[str] = []
        first = True
        yield "["
        for row in rows:
            parts.append(("\n" if first else ",\n") + json.dumps(export_record(row), allow_nan=False))
            first = False
            if len(parts) == _CHUNK:
                yield "".join(parts)
                parts.clear()
        yield "".join(parts) + "\n]\n"
