"""Alembic revisions, one file per schema change, named after what they change."""
