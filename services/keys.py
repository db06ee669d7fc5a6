"""API keys: generation, hashing, parsing, scope rules, and the key rows (create, revoke, verify).

A key looks like ``ht_<prefix>_<secret>``: `prefix` (10 hex characters) is stored in clear and
indexed so the key's row can be found, `secret` (32 random bytes, url-safe base64) is never stored;
only ``sha256(key)`` is. Keys are random 256-bit values, so a fast hash is enough (there is no
dictionary to attack) and verification stays cheap on every request. The comparison of hashes is
constant-time (:func:`hmac.compare_digest`), and a lookup miss still hashes and compares against a
dummy value so that timing does not tell a wrong prefix from a wrong secret.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import hmac
import re
import secrets
import threading
import time
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from hushtune.errors import FieldError, NotFoundError
from services.store import queries
from services.store.db import Store, StoreError
from services.store.models import ApiKey

SCOPES = ("read", "write", "admin")
KEY_PATTERN = re.compile(r"^ht_([0-9a-f]{10})_([A-Za-z0-9_-]{43})$")
_DUMMY_HASH = hashlib.sha256(b"hushtune-no-such-key").hexdigest()


def generate_key() -> tuple[str, str, str]:
    """Make a new key.

    Returns:
        `(key, prefix, key_hash)`: the full key (shown once to the user), its public prefix and the
        hex sha256 to store.
    """
    prefix = secrets.token_hex(5)
    key = f"ht_{prefix}_{secrets.token_urlsafe(32)}"
    return key, prefix, hash_key(key)


def hash_key(key: str) -> str:
    """Hex sha256 of the whole key string."""
    return hashlib.sha256(key.encode("utf-8")).hexdigest()


def parse_prefix(key: str) -> str | None:
    """The prefix of a well-formed key, or None for anything else."""
    match = KEY_PATTERN.match(key)
    return match.group(1) if match else None


def verify(key: str, stored_hash: str | None) -> bool:
    """Constant-time check of a presented key against a stored hash (None: no such key)."""
    expected = stored_hash if stored_hash is not None else _DUMMY_HASH
    ok = hmac.compare_digest(hash_key(key), expected)
    return ok and stored_hash is not None


def parse_scopes(text: str | Iterable[str]) -> tuple[str, ...]:
    """Normalise a scope list (`"read,write"` or an iterable) to a sorted, de-duplicated tuple.

    Raises:
        FieldError: naming `scopes` when a scope is unknown or the list is empty.
    """
    items = text.split(",") if isinstance(text, str) else list(text)
    scopes = sorted({s.strip().lower() for s in items if s.strip()})
    if not scopes:
        raise FieldError("scopes", "give at least one of read, write, admin")
    unknown = [s for s in scopes if s not in SCOPES]
    if unknown:
        raise FieldError("scopes", f"unknown scope(s) {', '.join(unknown)}; use read, write, admin")
    return tuple(scopes)


def has_scope(granted: Iterable[str], needed: str) -> bool:
    """Whether a key with `granted` scopes may act with `needed`; `admin` grants everything."""
    have = set(granted)
    return needed in have or "admin" in have


@dataclass(frozen=True)
class KeyIdentity:
    """Who presented a valid, unrevoked key."""

    key_id: int
    name: str
    scopes: tuple[str, ...]


def authenticate(store: Store, token: str) -> KeyIdentity | None:
    """The key a presented token belongs to, or None (malformed, unknown or revoked).

    Every candidate row is compared in constant time, and a miss still hashes and compares once,
    so timing does not tell a wrong prefix from a wrong secret. A match stamps ``last_used_at``
    (see :func:`touch`).
    """
    prefix = parse_prefix(token)
    rows: list[Any] = []
    if prefix is not None:
        with store.transaction() as session:
            rows = queries.keys_with_prefix(session, prefix)
    match = None
    for row in rows or [None]:
        if verify(token, row.key_hash if row is not None else None):
            match = row
    if match is None or match.revoked_at is not None:
        return None
    touch(store, match.id)
    return KeyIdentity(key_id=match.id, name=match.name, scopes=tuple(match.scopes or ()))


_LAST_USED_EVERY_S = 60.0
_last_used: dict[int, float] = {}
_last_used_lock = threading.Lock()


def touch(store: Store, key_id: int) -> None:
    """Record ``last_used_at``, at most once a minute per key and process.

    NOTE: the one write a read request can cause, and deliberately coarse: a write per request
    would serialize reads on SQLite. A failure is ignored (the stamp is advisory).
    """
    now = time.monotonic()
    with _last_used_lock:
        if now - _last_used.get(key_id, -1e18) < _LAST_USED_EVERY_S:
            return
        _last_used[key_id] = now
    try:
        with store.transaction(write=True) as session:
            row = session.get(ApiKey, key_id)
            if row is not None:
                row.last_used_at = dt.datetime.now(dt.UTC)
    except StoreError:
        pass


def create_key(store: Store, name: str, scopes: str | Iterable[str]) -> tuple[str, ApiKey]:
    """Make and store a key; return the key (to show once) and its row (hash only).

    Raises:
        FieldError: naming `name` or `scopes`.
    """
    name = name.strip()
    if not name or len(name) > 100:
        raise FieldError("name", "give 1 to 100 characters")
    parsed = parse_scopes(scopes)
    key, prefix, digest = generate_key()
    with store.transaction(write=True) as session:
        row = ApiKey(name=name, prefix=prefix, key_hash=digest, scopes=list(parsed))
        session.add(row)
        session.flush()
    return key, row


class KeyNotFound(NotFoundError):
    """No API key matches the reference."""


def revoke_key(store: Store, ref: str) -> ApiKey:
    """Revoke a key by id, prefix or name (a name must be unambiguous); revoking twice is harmless.

    Raises:
        KeyNotFound: nothing matches.
        FieldError: naming `key` when several keys have that name.
    """
    with store.transaction(write=True) as session:
        rows = queries.find_keys(session, ref)
        if not rows:
            raise KeyNotFound(f"no API key with id, prefix or name {ref!r}")
        if len(rows) > 1:
            raise FieldError("key", f"{len(rows)} keys are named {ref!r}; give the id or the prefix")
        row = rows[0]
        if row.revoked_at is None:
            row.revoked_at = dt.datetime.now(dt.UTC)
        return row


def list_keys(store: Store) -> list[ApiKey]:
    """Every key, oldest first."""
    with store.transaction() as session:
        return queries.list_keys(session)
