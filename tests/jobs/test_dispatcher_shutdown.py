"""A stopping scheduler hands its flights back at once; a crashed one's claims are taken over at once.

Real payloads through the in-process executor (``HOLD`` keeps a dispatch in flight, like a
flight still running on a pool), on SQLite and PostgreSQL. A *gone* claimant is one whose
name (``host:pid:random``) names a process of this host that no longer runs: a real child
process that was started and reaped.
"""

from __future__ import annotations

import socket
import subprocess

from services.executors.inprocess import HOLD, InProcessExecutor
from services.jobs import FlightDispatcher
from services.liveness import process_name
from services.store import Store
from tests.jobs.test_dispatcher import Clock, _dispatcher, _flights, _pump, _queue


def _dead_name() -> str:
    proc = subprocess.Popen(["true"])
    proc.wait()
    return f"{socket.gethostname()}:{proc.pid}:deadbeef"


def test_hand_back_queues_the_flights_without_counting_the_dispatch(store: Store) -> None:
    eid, ids = _queue(store, [5, 6])
    ex, clock = InProcessExecutor(parallelism=2), Clock()
    for fid in ids:
        ex.script(f"job:{fid}", HOLD)
    d = _dispatcher(store, clock)
    _pump(d, ex)
    assert [f[:2] for f in _flights(store, eid)] == [("running", 1)] * 2
    assert d.hand_back(ex) == 2
    assert [f[:2] for f in _flights(store, eid)] == [("queued", 0)] * 2 and d.in_flight == 0
    assert ex.outstanding == 0  # its tasks were forgotten
    nxt = _dispatcher(store, clock, name="next")
    _pump(nxt, InProcessExecutor(parallelism=2), 2)
    assert [f[:2] for f in _flights(store, eid)] == [("complete", 1)] * 2  # first attempt, at once


def test_the_claims_of_a_gone_scheduler_are_taken_over_on_the_first_sweep(store: Store) -> None:
    eid, ids = _queue(store, [7, 8])
    clock = Clock()
    held, live_ex = InProcessExecutor(parallelism=1), InProcessExecutor(parallelism=1)
    for ex in (held, live_ex):
        for fid in ids:
            ex.script(f"job:{fid}", HOLD)
    live = FlightDispatcher(store, name=process_name(), heartbeat_ttl_s=30.0, clock=clock)  # this process
    _pump(live, live_ex)  # claims the first flight
    gone = FlightDispatcher(store, name=_dead_name(), heartbeat_ttl_s=30.0, clock=clock)
    _pump(gone, held)  # claims the second; then its process died (the name's pid is gone)
    assert [f[:2] for f in _flights(store, eid)] == [("running", 1)] * 2
    # Both heartbeats are fresh (30 s ttl): only the gone claimant's flight is taken over, at once.
    successor = _dispatcher(store, clock, name="successor")
    ex = InProcessExecutor(parallelism=1)
    _pump(successor, ex, 2)
    assert [f[:2] for f in _flights(store, eid)] == [("running", 1), ("complete", 2)]
    assert [t.keys for t in ex.sent] == [[f"job:{ids[1]}"]]
