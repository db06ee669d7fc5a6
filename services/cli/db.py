"""``hushtune db upgrade|current``: apply or show the database schema revision (Alembic)."""

from __future__ import annotations

import argparse
import json

from services.cli import CliError
from services.cli._args import text
from services.cli._common import add_db_argument, settings_for


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("db", help="database schema: upgrade, current")
    sub = parser.add_subparsers(dest="db_command", metavar="ACTION", required=True)
    up = sub.add_parser("upgrade", help="apply the migrations shipped with this version")
    add_db_argument(up)
    up.add_argument("--revision", default="head", type=text(64), help="target revision (default: head)")
    up.set_defaults(func=_upgrade)
    cur = sub.add_parser("current", help="print the database's revision and this code's head")
    add_db_argument(cur)
    cur.add_argument("--json", action="store_true")
    cur.set_defaults(func=_current)


def _upgrade(args: argparse.Namespace) -> int:
    from alembic.script.revision import RevisionError
    from alembic.util import CommandError
    from sqlalchemy.exc import OperationalError

    from services.store import make_engine
    from services.store.migrate import upgrade

    url = settings_for(args).database_url
    _check_revision(args.revision)  # before connecting: an unknown revision touches no database
    engine = make_engine(url)
    try:
        rev = upgrade(engine, args.revision)
    except OperationalError as exc:
        raise CliError(f"cannot reach the database: {str(exc).splitlines()[0]}") from None
    except (CommandError, RevisionError) as exc:
        # Alembic's word for a revision it does not know ("Can't locate revision ...").
        raise CliError(f"--revision: {str(exc).splitlines()[0]}; see `hushtune db current`") from None
    finally:
        engine.dispose()
    print(f"database {engine.url.render_as_string(hide_password=True)} is at revision {rev}")
    return 0


def _check_revision(revision: str) -> None:
    """Refuse a revision this code does not ship (relative ones, ``+1``, are resolved by Alembic)."""
    from alembic.script import ScriptDirectory
    from alembic.script.revision import RevisionError
    from alembic.util import CommandError

    from services.store.migrate import alembic_config

    if revision.startswith(("+", "-")) or "@" in revision:
        return
    try:
        ScriptDirectory.from_config(alembic_config()).get_revisions(revision)
    except (CommandError, RevisionError) as exc:
        raise CliError(f"--revision: {str(exc).splitlines()[0]}; see `hushtune db current`") from None


def _current(args: argparse.Namespace) -> int:
    from sqlalchemy.exc import OperationalError

    from services.store import make_engine
    from services.store.migrate import current_revision, head_revision

    engine = make_engine(settings_for(args).database_url)
    try:
        cur = current_revision(engine)
    except OperationalError as exc:
        raise CliError(f"cannot reach the database: {str(exc).splitlines()[0]}") from None
    finally:
        engine.dispose()
    head = head_revision()
    if args.json:
        print(json.dumps({"current": cur, "head": head, "up_to_date": cur == head}))
    else:
        print(f"current: {cur}\nhead:    {head}")
    return 0
