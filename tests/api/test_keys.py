"""API key primitives: format, hashing, constant-time verification, scopes."""

from __future__ import annotations

import hashlib

import pytest

from services import keys


def test_generated_keys_are_unique_parseable_and_hashed_not_stored() -> None:
    made = [keys.generate_key() for _ in range(50)]
    assert len({k for k, _, _ in made}) == 50
    for key, prefix, digest in made:
        assert keys.parse_prefix(key) == prefix
        assert digest == hashlib.sha256(key.encode()).hexdigest()
        assert key not in digest and prefix in key


def test_verify_accepts_only_the_exact_key() -> None:
    key, _, digest = keys.generate_key()
    assert keys.verify(key, digest)
    assert not keys.verify(key[:-1] + ("A" if key[-1] != "A" else "B"), digest)
    assert not keys.verify(key, None)  # unknown key: compared against a dummy, still False


@pytest.mark.parametrize("bad", ["", "Bearer x", "ht_123_abc", "ht_zzzzzzzzzz_" + "a" * 43, "x" * 100])
def test_malformed_keys_have_no_prefix(bad: str) -> None:
    assert keys.parse_prefix(bad) is None


def test_scopes_normalised_and_checked() -> None:
    assert keys.parse_scopes("write, read,read") == ("read", "write")
    with pytest.raises(ValueError, match="scopes"):
        keys.parse_scopes("read,delete")
    with pytest.raises(ValueError, match="scopes"):
        keys.parse_scopes(" , ")
    assert keys.has_scope(("read",), "read")
    assert not keys.has_scope(("read",), "write")
    assert not keys.has_scope(("write",), "admin")
    assert all(keys.has_scope(("admin",), s) for s in keys.SCOPES)
