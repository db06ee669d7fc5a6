"""The evaluation cache: a trial may take its result from an earlier identical trial.

``trials.cached_from`` is the id of the trial (same study) whose simulation a cache hit copied:
same gains (exact bytes), same scenario, same effective seed, so the same result bit for bit
(``services.studies.cache``); NULL for a trial that was simulated itself. It is a plain column,
not a foreign key: the origin is always a trial of the same study and is deleted with it, and a
self-reference would make deleting a large study check every trial against every other.
``studies.n_cached`` counts the study's cache hits, so ``simulations = evaluations - n_cached``
is read from the study row alone. Existing studies had no cache: 0 and NULL are their truth.

Revision ID: 0004_evaluation_cache
Revises: 0003_flights
Create Date: 2026-12-20
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0004_evaluation_cache"
down_revision: str | None = "0003_flights"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

BigId = sa.BigInteger().with_variant(sa.Integer(), "sqlite")


def upgrade() -> None:
    with op.batch_alter_table("trials", schema=None) as batch_op:
        batch_op.add_column(sa.Column("cached_from", BigId, nullable=True))
    with op.batch_alter_table("studies", schema=None) as batch_op:
        batch_op.add_column(sa.Column("n_cached", sa.Integer(), nullable=False, server_default="0"))


def downgrade() -> None:
    with op.batch_alter_table("studies", schema=None) as batch_op:
        batch_op.drop_column("n_cached")
    with op.batch_alter_table("trials", schema=None) as batch_op:
        batch_op.drop_column("cached_from")
