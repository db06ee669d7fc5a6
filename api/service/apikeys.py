"""API key administration (used by `hushtune apikey` and by tests): create, revoke, list."""

from __future__ import annotations

import datetime as dt

from sqlalchemy import select

from api import keys
from services.store.db import Store
from services.store.models import ApiKey


def create_key(store: Store, name: str, scopes: str | list[str] | tuple[str, ...]) -> tuple[str, ApiKey]:
    """Make and store a key; return the key (to show once) and its row (hash only).

    Raises:
        ValueError: naming `name` or `scopes`.
    """
    name = name.strip()
    if not name or len(name) > 100:
        raise ValueError("name: give 1 to 100 characters")
    parsed = keys.parse_scopes(scopes)
    key, prefix, digest = keys.generate_key()
    with store.transaction(write=True) as session:
        row = ApiKey(name=name, prefix=prefix, key_hash=digest, scopes=list(parsed))
        session.add(row)
        session.flush()
    return key, row


def revoke_key(store: Store, ref: str) -> ApiKey:
    """Revoke a key by id, prefix or name (a name must be unambiguous).

    Raises:
        ValueError: naming `key` when nothing or several keys match.
    """
    with store.transaction(write=True) as session:
        rows: list[ApiKey] = []
        if ref.isdigit():
            row = session.get(ApiKey, int(ref))
            rows = [row] if row is not None else []
        if not rows:
            rows = list(session.scalars(select(ApiKey).where(ApiKey.prefix == ref)))
        if not rows:
            rows = list(
                session.scalars(select(ApiKey).where(ApiKey.name == ref, ApiKey.revoked_at.is_(None)))
            )
        if not rows:
            raise ValueError(f"key: no API key with id, prefix or name {ref!r}")
        if len(rows) > 1:
            raise ValueError(f"key: {len(rows)} keys are named {ref!r}; give the id or the prefix")
        row = rows[0]
        if row.revoked_at is None:
            row.revoked_at = dt.datetime.now(dt.UTC)
        return row


def list_keys(store: Store) -> list[ApiKey]:
    with store.transaction() as session:
        return list(session.scalars(select(ApiKey).order_by(ApiKey.id)))
