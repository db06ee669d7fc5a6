"""The seam for work beside trials: a ``WorkSource`` the scheduler drives with its executor.

The scheduler owns one executor and gives other work (controller evaluations, traces,
noise maps) a share of it: while it runs it calls every source's ``dispatch`` at least
every ``DISPATCH_EVERY_S`` seconds (between studies and while a generation is in
flight), and hands each source the outcomes whose key starts with its ``prefix``.

Contract for an implementation:
- ``prefix`` (e.g. ``"job:"``) starts every key the source submits, and no other
  source's or the scheduler's (``"trial:"``, ``"baseline:"``).
- ``dispatch(executor)`` claims queued work from the database and submits it with its
  own keys; it returns quickly (it never waits for results). It owns its deadlines and
  retries, and forgets only task ids it submitted itself.
- ``accept(outcomes)`` stores results; it must be idempotent, because an outcome may
  arrive twice or after the source gave up on it (a finished item is final).
- Both run on the scheduler's thread; an exception propagates out of the scheduler's
  loop, so a source catches what it can recover from (a database hiccup) itself.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from services.executors.base import Executor, Outcome

DISPATCH_EVERY_S = 0.25
"""Longest gap between two ``dispatch`` calls while the scheduler runs [s]."""


@runtime_checkable
class WorkSource(Protocol):
    """Work items other than trials, dispatched through the scheduler's executor."""

    prefix: str
    """The key prefix of this source's items (routing of outcomes)."""

    def dispatch(self, executor: Executor) -> None:
        """Claim queued work and submit it to ``executor``; never blocks long."""

    def accept(self, outcomes: list[Outcome]) -> None:
        """Store the outcomes of this source's items (idempotent)."""
