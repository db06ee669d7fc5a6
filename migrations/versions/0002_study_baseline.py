"""The study's baseline, evaluated once when the study first runs and never changed afterwards.

``studies.baseline`` holds ``{"source": "warm_start" | "manual", "gains": [15 floats],
"seed": int, "evaluation": Evaluation.to_dict()}``: the study's warm start (the manual gains when
it has none) flown on the study's own scenario with the seed trial 0 gets. Every report of "best
against baseline" (CLI, API, dashboard) reads it from here.

Revision ID: 0002_study_baseline
Revises: 0001_initial
Create Date: 2026-12-18
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0002_study_baseline"
down_revision: str | None = "0001_initial"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("studies", schema=None) as batch_op:
        batch_op.add_column(sa.Column("baseline", sa.JSON(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("studies", schema=None) as batch_op:
        batch_op.drop_column("baseline")
