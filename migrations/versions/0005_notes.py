"""Notes: a free-text note on each study and each controller, written by its owner.

Adds ``studies.note`` and ``controllers.note`` (``TEXT``, not null, empty by default; existing
rows get the empty note). A note is free text of at most 2000 characters, checked before it is
written (``services.studies.spec.Description``: tab and newlines but no other control character).

Revision ID: 0005_notes
Revises: 0004_evaluation_cache
Create Date: 2026-12-21
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0005_notes"
down_revision: str | None = "0004_evaluation_cache"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

_TABLES = ("studies", "controllers")


def upgrade() -> None:
    for table in _TABLES:
        with op.batch_alter_table(table, schema=None) as batch_op:
            batch_op.add_column(sa.Column("note", sa.Text(), nullable=False, server_default=""))


def downgrade() -> None:
    for table in _TABLES:
        with op.batch_alter_table(table, schema=None) as batch_op:
            batch_op.drop_column("note")
