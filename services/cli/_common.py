"""Helpers shared by the sub-commands: database options, settings and error mapping."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from services.cli import CliError
from services.cli._args import check_sqlite_directory, database_url
from services.settings import Settings, get_settings
from services.store import SchemaMismatch, Store, StoreUnavailable, open_store

#: The command-line flag of each setting a command may override.
FLAGS = {
    "database_url": "--db",
    "chunk_size": "--chunk-size",
    "executor": "--executor",
    "broker_url": "--broker",
    "local_workers": "--workers",
    "host": "--host",
    "port": "--port",
}


def add_db_argument(parser: argparse.ArgumentParser) -> None:
    """Add ``--db URL`` (default ``HUSHTUNE_DATABASE_URL`` or ``sqlite:///./hushtune.db``)."""
    parser.add_argument(
        "--db",
        metavar="URL",
        type=database_url,
        default=None,
        help="database URL (default: HUSHTUNE_DATABASE_URL)",
    )


def status_text(status: str, stop_reason: str | None, error: str | None) -> str:
    """A study's status as the CLI prints it: ``completed (max_evaluations)``, ``failed (error): why``.

    The stored ``error`` is the only place a failed study says what went wrong (bad settings, every
    trial failing), so it is printed with the status, on one line.
    """
    text = status if not stop_reason else f"{status} ({stop_reason})"
    if error:
        text += ": " + " ".join(error.split())
    return text


def settings_error(exc: Exception, *, from_flags: set[str]) -> CliError:
    """A one-line ``CliError`` for invalid settings, naming the flag or the ``HUSHTUNE_*`` variable."""
    from pydantic import ValidationError

    if isinstance(exc, ValidationError) and exc.errors():
        err = exc.errors()[0]
        field = str(err["loc"][0]) if err["loc"] else ""
        reason = str(err["msg"]).removeprefix("Value error, ").removeprefix(f"{field}: ")
        where = FLAGS.get(field, field) if field in from_flags else f"HUSHTUNE_{field.upper()}"
        return CliError(f"{where}: {reason}" if field else reason)
    return CliError(str(exc).splitlines()[0])


def base_settings(model: Any = None) -> Any:
    """The process settings from the environment (``model``: a subclass, e.g. the API's)."""
    from pydantic import ValidationError

    try:
        return get_settings() if model is None else model()
    except ValidationError as exc:
        raise settings_error(exc, from_flags=set()) from None


def settings_for(args: argparse.Namespace, **overrides: object) -> Settings:
    """The process settings with ``--db`` and other command-line overrides applied."""
    from pydantic import ValidationError

    base = base_settings()
    values = {k: v for k, v in overrides.items() if v is not None}
    if getattr(args, "db", None):
        values["database_url"] = args.db
    try:
        settings = base if not values else Settings(**{**base.model_dump(), **values})
    except ValidationError as exc:
        raise settings_error(exc, from_flags=set(values)) from None
    check_sqlite_directory(settings.database_url, _env_db_error)
    return settings


def _env_db_error(reason: str) -> Any:
    raise CliError(f"database: {reason}")


def sqlite_file(url: str) -> Path | None:
    """The file of a SQLite URL (None for another database or an in-memory one)."""
    if not url.startswith("sqlite") or ":///" not in url:
        return None
    path = url.split(":///", 1)[1].split("?", 1)[0]
    if not path or path == ":memory:" or path.startswith("file:"):
        return None
    return Path(path).expanduser()


def open_database(url: str, *, create_if_blank: bool = False) -> Store:
    """Open the database, mapping schema and connection problems to one-line errors.

    Without ``create_if_blank`` a SQLite file that does not exist is refused as such: opening it
    would leave an empty file behind for a command that only reads.
    """
    path = sqlite_file(url)
    if not create_if_blank and path is not None and not path.exists():
        raise CliError(f"database {url} does not exist; create it with `hushtune db upgrade --db {url}`")
    try:
        return open_store(url, create_if_blank=create_if_blank)
    except SchemaMismatch as exc:
        raise CliError(str(exc)) from None
    except StoreUnavailable as exc:
        raise CliError(str(exc)) from None
    except ValueError as exc:
        raise CliError(str(exc)) from None


def announce_compile(settings: Settings | None = None) -> None:
    """Say on stderr that the simulator is about to be compiled, when its cache is cold.

    Cheap (no numba import). With ``settings`` naming the Celery executor nothing compiles in
    this process or its pool, so nothing is said.
    """
    if settings is not None and settings.executor != "local":
        return
    from sim.compile import announce_compile as announce

    announce()

