"""`hushtune apikey create|revoke|list`: manage the API keys of the REST API.

The key is printed once, at creation; only its hash is stored.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from services.cli import CliError
from services.cli._args import database_url, text


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("apikey", help="create, revoke or list API keys")
    parser.add_argument("--db", type=database_url, help="database URL (default: HUSHTUNE_DATABASE_URL)")
    sub = parser.add_subparsers(dest="apikey_command", metavar="ACTION", required=True)
    create = sub.add_parser("create", help="create a key and print it once")
    create.add_argument("--name", required=True, type=text(100), help="who or what the key is for")
    create.add_argument(
        "--scopes", default="read", type=text(100), help="comma-separated: read, write, admin (default: read)"
    )
    create.add_argument("--json", action="store_true", help="print JSON")
    revoke = sub.add_parser("revoke", help="revoke a key (by id, prefix or name)")
    revoke.add_argument("key", type=text(100), help="id, prefix or name of the key")
    lst = sub.add_parser("list", help="list keys (never the keys themselves)")
    lst.add_argument("--json", action="store_true", help="print JSON")
    for sub_parser in (create, revoke, lst):
        # Also accepted after the action (`hushtune apikey create --db URL ...`).
        sub_parser.add_argument("--db", type=database_url, default=argparse.SUPPRESS, help="database URL")
    parser.set_defaults(func=handle)


def _store(url: str | None) -> Any:
    from services.cli._common import base_settings
    from services.store import SchemaMismatch, StoreError, open_store

    try:
        # A key for a brand-new embedded database is a normal first step: create its schema.
        return open_store(url or base_settings().database_url, create_if_blank=True)
    except SchemaMismatch as exc:
        raise CliError(str(exc)) from None
    except (StoreError, ValueError) as exc:
        raise CliError(f"cannot open the database: {exc}") from None


def handle(args: argparse.Namespace) -> int:
    from services import keys as apikeys

    store = _store(args.db)
    try:
        if args.apikey_command == "create":
            key, row = apikeys.create_key(store, args.name, args.scopes)  # FieldError: one line
            if args.json:
                print(
                    json.dumps(
                        {
                            "id": row.id,
                            "name": row.name,
                            "prefix": row.prefix,
                            "scopes": row.scopes,
                            "key": key,
                        }
                    )
                )
            else:
                print(key)
                print(f"# key {row.id} ({row.name}, scopes {','.join(row.scopes)}); shown once, store it now")
            return 0
        if args.apikey_command == "revoke":
            row = apikeys.revoke_key(store, args.key)  # KeyNotFound / FieldError: one line
            print(f"revoked key {row.id} ({row.name}, prefix {row.prefix})")
            return 0
        rows = apikeys.list_keys(store)
        if args.json:
            print(
                json.dumps(
                    [
                        {
                            "id": r.id,
                            "name": r.name,
                            "prefix": r.prefix,
                            "scopes": r.scopes,
                            "created_at": r.created_at.isoformat(),
                            "revoked": r.revoked_at is not None,
                        }
                        for r in rows
                    ]
                )
            )
        else:
            print(f"{'id':>4}  {'prefix':<10}  {'scopes':<18}  {'state':<8}  name")
            for r in rows:
                state = "revoked" if r.revoked_at else "active"
                print(f"{r.id:>4}  {r.prefix:<10}  {','.join(r.scopes):<18}  {state:<8}  {r.name}")
        return 0
    finally:
        store.dispose()
