"""Objectives: each trial's objective vector, and each study's Pareto front and its hypervolume.

Adds ``trials.objectives`` (JSON, null: a single-objective study, a failed trial, or an
infeasible flight; else the values of the study spec's ``objectives`` in their order and
natural units) and ``studies.pareto`` (JSON, null for single-objective studies: the front's
trial numbers, the fixed reference point and the hypervolume after each told generation;
``services.studies.pareto``). Existing rows keep null.

Revision ID: 0008_objectives
Revises: 0007_told_order
Create Date: 2026-12-21
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0008_objectives"
down_revision: str | None = "0007_told_order"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("trials", schema=None) as batch_op:
        batch_op.add_column(sa.Column("objectives", sa.JSON(), nullable=True))
    with op.batch_alter_table("studies", schema=None) as batch_op:
        batch_op.add_column(sa.Column("pareto", sa.JSON(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("studies", schema=None) as batch_op:
        batch_op.drop_column("pareto")
    with op.batch_alter_table("trials", schema=None) as batch_op:
        batch_op.drop_column("objectives")
