"""Asynchronous studies: the order in which results were told, recorded on the trials.

``told_seq`` is the 1-based position of the trial's result in the optimizer's tell sequence and
``asked_after`` the number of results told when the trial was asked (both NULL for generational
studies, whose order is implied by generation and number). Together they make an asynchronous
study replayable: a restarted scheduler continues from them, and the whole run can be replayed
on a fresh optimizer (``services.studies.asynchronous.replay``).

Revision ID: 0007_told_order
Revises: 0006_trial_sort_indexes
Create Date: 2026-12-21
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0007_told_order"
down_revision: str | None = "0006_trial_sort_indexes"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("trials") as batch:
        batch.add_column(sa.Column("told_seq", sa.Integer(), nullable=True))
        batch.add_column(sa.Column("asked_after", sa.Integer(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("trials") as batch:
        batch.drop_column("asked_after")
        batch.drop_column("told_seq")
