"""Trial table indexes: one per sortable column, each ending in the trial number.

The dashboard's trial table sorts a study's trials by number, status, cost, any of the nine terms
of Eq. 17, active seconds at completion or abort reason, and pages through them. Each sort is an
index range scan on ``(study_id, column, number)`` (the number breaks ties, so pages are stable),
and the page query reads only the index (``services.store.queries.list_trials``), so a page of a
study of 100,000 trials costs the same at offset 0 and at offset 99,900. The former
``(study_id, status)`` and ``(study_id, cost)`` indexes are rebuilt with the number appended
(same names; every query they served is still served). On PostgreSQL each index also carries
(``INCLUDE``) the columns the table filters on (status, abort reason, cost), so a filtered page or
count is an index-only scan too.

Revision ID: 0006_trial_sort_indexes
Revises: 0005_notes
Create Date: 2026-12-21
"""

from __future__ import annotations

from collections.abc import Sequence

from alembic import op

revision: str = "0006_trial_sort_indexes"
down_revision: str | None = "0005_notes"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

# Written out (not imported from the models, which may move on): hushtune.names.TERM_NAMES of today.
_TERMS = (
    "mission_time",
    "final_distance",
    "attitude_oscillation",
    "thrust_oscillation",
    "completion",
    "overshoot",
    "power",
    "noise",
    "no_movement",
)
_FILTERED = ("status", "abort_reason", "cost")
_REBUILT = ("status", "cost")
_NEW = (*_TERMS, "elapsed_s", "abort_reason")


def upgrade() -> None:
    for col in _REBUILT:
        op.drop_index(f"ix_trials_study_id_{col}", table_name="trials")
    for col in (*_REBUILT, *_NEW):
        include = [f for f in _FILTERED if f != col]
        op.create_index(
            f"ix_trials_study_id_{col}", "trials", ["study_id", col, "number"], postgresql_include=include
        )


def downgrade() -> None:
    for col in (*_REBUILT, *_NEW):
        op.drop_index(f"ix_trials_study_id_{col}", table_name="trials")
    for col in _REBUILT:
        op.create_index(f"ix_trials_study_id_{col}", "trials", ["study_id", col])
