"""Helpers shared by the sub-commands: database options and error mapping."""

from __future__ import annotations

import argparse

from services.cli import CliError
from services.settings import Settings, get_settings
from services.store import SchemaMismatch, Store, StoreUnavailable, open_store


def add_db_argument(parser: argparse.ArgumentParser) -> None:
    """Add ``--db URL`` (default ``HUSHTUNE_DATABASE_URL`` or ``sqlite:///./hushtune.db``)."""
    parser.add_argument(
        "--db", metavar="URL", default=None, help="database URL (default: HUSHTUNE_DATABASE_URL)"
    )


def settings_for(args: argparse.Namespace, **overrides: object) -> Settings:
    """The process settings with ``--db`` and other command-line overrides applied."""
    base = get_settings()
    values = {k: v for k, v in overrides.items() if v is not None}
    if getattr(args, "db", None):
        values["database_url"] = args.db
    try:
        return base.model_copy(update=values) if not values else Settings(**{**base.model_dump(), **values})
    except ValueError as exc:
        raise CliError(str(exc).splitlines()[0]) from None


def open_database(url: str, *, create_if_blank: bool = False) -> Store:
    """Open the database, mapping schema and connection problems to one-line errors."""
    try:
        return open_store(url, create_if_blank=create_if_blank)
    except SchemaMismatch as exc:
        raise CliError(str(exc)) from None
    except StoreUnavailable as exc:
        raise CliError(str(exc)) from None
    except ValueError as exc:
        raise CliError(str(exc)) from None
