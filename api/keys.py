"""API keys: generation, hashing, parsing and scope rules (pure functions, no database).

A key looks like ``ht_<prefix>_<secret>``: `prefix` (10 hex characters) is stored in clear and
indexed so the key's row can be found, `secret` (32 random bytes, url-safe base64) is never stored;
only ``sha256(key)`` is. Keys are random 256-bit values, so a fast hash is enough (there is no
dictionary to attack) and verification stays cheap on every request. The comparison of hashes is
constant-time (:func:`hmac.compare_digest`), and a lookup miss still hashes and compares against a
dummy value so that timing does not tell a wrong prefix from a wrong secret.
"""

from __future__ import annotations

import hashlib
import hmac
import re
import secrets
from collections.abc import Iterable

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
        ValueError: naming `scopes` when a scope is unknown or the list is empty.
    """
    items = text.split(",") if isinstance(text, str) else list(text)
    scopes = sorted({s.strip().lower() for s in items if s.strip()})
    if not scopes:
        raise ValueError("scopes: give at least one of read, write, admin")
    unknown = [s for s in scopes if s not in SCOPES]
    if unknown:
        raise ValueError(f"scopes: unknown scope(s) {', '.join(unknown)}; use read, write, admin")
    return tuple(scopes)


def has_scope(granted: Iterable[str], needed: str) -> bool:
    """Whether a key with `granted` scopes may act with `needed`; `admin` grants everything."""
    granted = set(granted)
    return needed in granted or "admin" in granted
