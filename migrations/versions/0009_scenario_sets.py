"""Scenario sets: a study's set of scenarios, its held-out report, each trial's per-scenario costs.

Adds ``studies.scenario_set`` (JSON, NULL for a one-scenario study: ``{"train": ScenarioSet,
"heldout": ScenarioSet | null}``, resolved at creation), ``studies.heldout`` (JSON, NULL until a
study with held-out scenarios ends: the best gains flown over them) and ``trials.scenario_results``
(JSON, NULL unless the study has a set: one ``{"entry", "seed", "cost", "terms", "abort_reason",
"weight"}`` per scenario). Existing rows keep NULL and mean exactly what they meant.

Revision ID: 0009_scenario_sets
Revises: 0008_objectives
Create Date: 2026-12-21
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0009_scenario_sets"
down_revision: str | None = "0008_objectives"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

_COLUMNS = (("studies", "scenario_set"), ("studies", "heldout"), ("trials", "scenario_results"))


def upgrade() -> None:
    for table, column in _COLUMNS:
        with op.batch_alter_table(table, schema=None) as batch_op:
            batch_op.add_column(sa.Column(column, sa.JSON(), nullable=True))


def downgrade() -> None:
    for table, column in reversed(_COLUMNS):
        with op.batch_alter_table(table, schema=None) as batch_op:
            batch_op.drop_column(column)
