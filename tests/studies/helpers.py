"""Reading and writing study rows in the scheduler tests (each in its own short transaction)."""

from __future__ import annotations

from typing import Any

from sqlalchemy import select

from services.store import Store
from services.store.models import Study, Trial
from services.studies.service import create_study


def create(store: Store, spec: dict[str, Any]) -> int:
    """Create a study from ``spec`` (the service's path); its id."""
    with store.transaction(write=True) as s:
        return create_study(s, spec).id


def trials(store: Store, study_id: int) -> list[Trial]:
    """The study's trials in number order (detached snapshots)."""
    with store.transaction() as s:
        return list(s.scalars(select(Trial).where(Trial.study_id == study_id).order_by(Trial.number)))


def study(store: Store, study_id: int) -> Study:
    """The study row (a detached snapshot)."""
    with store.transaction() as s:
        row = s.get(Study, study_id)
        assert row is not None
        return row
