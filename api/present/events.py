"""The event stream of a study: polls the study row and emits what changed.

Events (data is JSON):
- `progress`: `{"status", "evaluations_done", "simulations", "max_evaluations", "active_seconds",
  "evaluations_per_s", "eta_seconds", "best_cost"}`, whenever one of them changes (`simulations`:
  the evaluations that were flown, i.e. without the evaluation cache's hits);
- `best`: `{"trial_id", "trial_number", "cost"}` when a new best trial appears;
- `end`: the final progress, when the study is completed, failed or cancelled (then the stream
  closes). A comment line every 15 s keeps idle connections open.

Polling the denormalised study row (one primary-key read per interval) costs the database nothing
measurable and needs no broker; the stream stops when the client goes away or after `max_s`.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import AsyncIterator
from typing import Any

from fastapi import Request
from starlette.concurrency import run_in_threadpool

from api import sse
from api.present.studies import progress
from hushtune.names import FINAL_STUDY_STATUSES
from services.store import queries
from services.store.db import Store, StoreError

KEEPALIVE_S = 15.0


def _snapshot(store: Store, study_id: int) -> tuple[dict[str, Any], dict[str, Any] | None] | None:
    with store.transaction() as session:
        study = queries.get_study(session, study_id)
        if study is None:
            return None
        p = progress(study)
        best = None
        if study.best_trial_id is not None:
            number = queries.trial_number(session, study.best_trial_id)
            best = {"trial_id": study.best_trial_id, "trial_number": number, "cost": study.best_cost}
    snap = {
        "status": study.status,
        "evaluations_done": p.evaluations_done,
        "simulations": p.simulations,
        "max_evaluations": p.max_evaluations,
        "active_seconds": round(p.active_seconds, 3),
        "evaluations_per_s": p.evaluations_per_s,
        "eta_seconds": p.eta_seconds,
        "best_cost": p.best_cost,
    }
    return snap, best


async def study_stream(
    store: Store, study_id: int, request: Request, interval_s: float, max_s: float
) -> AsyncIterator[str]:
    """Yield SSE frames for one study until it is final, the client leaves, or `max_s` passes."""
    started = last_sent = time.monotonic()
    last: dict[str, Any] | None = None
    last_best_id: int | None = None
    seq = 0
    yield sse.comment("hushtune study events")
    while True:
        snap: tuple[dict[str, Any], dict[str, Any] | None] | str | None
        try:
            snap = await run_in_threadpool(_snapshot, store, study_id)
        except StoreError:
            snap = "unavailable"  # a database outage: say so, keep the stream, retry
        now = time.monotonic()
        if snap is None:
            seq += 1
            yield sse.event("end", {"status": "deleted"}, event_id=seq)
            return
        if isinstance(snap, str):
            yield sse.comment("database unavailable")
        else:
            state, best = snap
            if best is not None and best["trial_id"] != last_best_id:
                last_best_id = best["trial_id"]
                seq += 1
                yield sse.event("best", best, event_id=seq, retry_ms=3000 if seq == 1 else None)
                last_sent = now
            if state != last:
                last = state
                seq += 1
                yield sse.event("progress", state, event_id=seq, retry_ms=3000 if seq == 1 else None)
                last_sent = now
            if state["status"] in FINAL_STUDY_STATUSES:
                seq += 1
                yield sse.event("end", state, event_id=seq)
                return
        if now - started >= max_s or await request.is_disconnected():
            return
        if now - last_sent >= KEEPALIVE_S:
            yield sse.comment()
            last_sent = now
        await asyncio.sleep(interval_s)
