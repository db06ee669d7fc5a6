"""Leases: one scheduler at a time per study, takeover only after expiry, fenced writes."""

from __future__ import annotations

import datetime as dt

import pytest
from sqlalchemy import update

from services.store import Store
from services.store.models import Study
from services.studies import lease
from services.studies.service import create_study
from services.studies.testing import short_spec


@pytest.fixture(params=["sqlite", pytest.param("postgresql", marks=pytest.mark.integration)])
def any_store(request: pytest.FixtureRequest, sqlite_store: Store):  # type: ignore[no-untyped-def]
    if request.param == "sqlite":
        yield sqlite_store
        return
    pg_url = request.getfixturevalue("pg_url")
    store = Store(pg_url)
    yield store
    store.dispose()


def test_lease_is_exclusive_until_it_expires(any_store: Store) -> None:
    with any_store.transaction(write=True) as s:
        sid = create_study(s, short_spec("lease", "random", n=4)).id
    with any_store.transaction(write=True) as s:
        assert lease.acquire(s, sid, "A", ttl_s=60)
    with any_store.transaction(write=True) as s:
        assert not lease.acquire(s, sid, "B", ttl_s=60)
        assert sid not in lease.runnable_study_ids(s)
        assert lease.has_runnable(s)
    with any_store.transaction(write=True) as s:
        assert lease.acquire(s, sid, "A", ttl_s=60)  # re-acquiring our own lease is harmless
        lease.fence(s, sid, "A", ttl_s=60, active_delta_s=1.5)
    # A stalls past its expiry: B takes over, and A's next fenced write is refused.
    past = dt.datetime.now(dt.UTC) - dt.timedelta(seconds=1)
    with any_store.transaction(write=True) as s:
        s.execute(update(Study).where(Study.id == sid).values(lease_expires_at=past))
    with any_store.transaction(write=True) as s:
        assert lease.acquire(s, sid, "B", ttl_s=60)
    with pytest.raises(lease.LeaseLost), any_store.transaction(write=True) as s:
        lease.fence(s, sid, "A", ttl_s=60)
    with any_store.transaction(write=True) as s:
        study = lease.fence(s, sid, "B", ttl_s=60)
        assert study.lease_owner == "B" and study.active_seconds == pytest.approx(1.5)
        lease.release(s, sid, "A")  # not ours: no effect
        assert s.get(Study, sid).lease_owner == "B"  # type: ignore[union-attr]
        lease.release(s, sid, "B")
    with any_store.transaction() as s:
        assert s.get(Study, sid).lease_owner is None  # type: ignore[union-attr]
