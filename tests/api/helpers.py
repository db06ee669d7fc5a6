"""Direct database writes for tests that need stored trials without running a study."""

from __future__ import annotations

import datetime as dt
import socket
import threading
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any

import httpx
from sqlalchemy import update

from services.store.db import Store
from services.store.models import TERM_NAMES, Study, Trial

GAINS = [0.7, 0.01, 0.09, 0.7, 0.0, 0.1, 20.0, 1.0, 0.01, 1.0, 0.01, 0.01, 150.0, 10.0, 1.0]


def add_trials(
    store: Store,
    study_id: int,
    costs: Sequence[float | None],
    *,
    statuses: Sequence[str] | None = None,
    status: str | None = None,
) -> list[int]:
    """Insert trials numbered 0.. with the given costs (None: pending) and update the counters.

    Each complete trial's terms split its cost evenly, so they sum to the cost as in the simulator.
    Returns the trial ids.
    """
    t0 = dt.datetime(2026, 1, 1, tzinfo=dt.UTC)
    ids = []
    with store.transaction(write=True) as s:
        study = s.get(Study, study_id)
        best = (None, None)
        n_complete = n_failed = 0
        for i, c in enumerate(costs):
            st = statuses[i] if statuses else ("pending" if c is None else "complete")
            terms = {
                t: (c / len(TERM_NAMES) if c is not None and st == "complete" else None) for t in TERM_NAMES
            }
            trial = Trial(
                study_id=study_id,
                number=i,
                generation=i // 10,
                gains=[g * (1 + 0.001 * (i + 1)) for g in GAINS],  # never exactly the manual set
                seed=0,
                status=st,
                attempts=1,
                cost=c,
                created_at=t0,
                completed_at=t0 + dt.timedelta(seconds=i + 1) if st in ("complete", "failed") else None,
                elapsed_s=float(i + 1) * 0.5 if st in ("complete", "failed") else None,
                mission_time_s=60.0 if st == "complete" else None,
                **terms,
            )
            s.add(trial)
            s.flush()
            ids.append(trial.id)
            if st == "complete":
                n_complete += 1
                if best[1] is None or c < best[1]:
                    best = (trial.id, c)
            elif st == "failed":
                n_failed += 1
        s.execute(
            update(Study)
            .where(Study.id == study_id)
            .values(
                n_complete=study.n_complete + n_complete,
                n_failed=study.n_failed + n_failed,
                next_number=len(costs),
                best_trial_id=best[0],
                best_cost=best[1],
                active_seconds=0.5 * len(costs),
                **({"status": status} if status else {}),
            )
        )
    return ids


def post_study(base: str, spec: dict[str, Any], headers: dict[str, str]) -> int:
    """Submit ``spec`` to the live server at ``base`` (``POST /api/v1/studies``); the new study's id."""
    r = httpx.post(f"{base}/api/v1/studies", json=spec, headers=headers)
    assert r.status_code == 201, r.text
    return int(r.json()["id"])


def set_status(store: Store, study_id: int, status: str) -> None:
    with store.transaction(write=True) as s:
        s.execute(update(Study).where(Study.id == study_id).values(status=status))


@contextmanager
def live_api(app: Any) -> Iterator[str]:
    """Serve ``app`` with uvicorn on a free localhost port in a thread; yield its base URL.

    Waits until ``/health`` answers, and stops the server on exit.
    """
    import uvicorn

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.time() + 30
        while time.time() < deadline:
            try:
                if httpx.get(f"{base}/health", timeout=1).status_code == 200:
                    break
            except httpx.HTTPError:
                time.sleep(0.1)
        yield base
    finally:
        server.should_exit = True
        thread.join(timeout=20)


def store_baseline(store: Store, study_id: int, *, seed: int | None = None, error: str | None = None) -> dict:
    """Write ``studies.baseline`` the way the scheduler does when a study first runs.

    The warm start (the manual gains when the study has none) flown with the real simulator
    (``sim.engine.evaluate``) on the study's own scenario, with ``seed`` (default: the study seed,
    i.e. trial 0's seed under common seeding); with ``error``, the failed form instead.
    Returns the stored value.
    """
    import numpy as np

    from sim.engine import evaluate
    from sim.gains import named_gains
    from sim.params import Scenario

    with store.transaction() as s:
        study = s.get(Study, study_id)
        assert study is not None
        scenario, warm, study_seed = study.scenario, study.warm_start_gains, study.seed
    source = "warm_start" if warm is not None else "manual"
    gains = [float(g) for g in (warm if warm is not None else named_gains("manual"))]
    seed = int(study_seed if seed is None else seed)
    value: dict[str, Any] = {"source": source, "gains": gains, "seed": seed}
    if error is None:
        ev = evaluate(np.asarray([gains]), Scenario.from_dict(scenario), np.asarray([seed]))[0]
        value["evaluation"] = ev.to_dict()
    else:
        value["error"] = error
    with store.transaction(write=True) as s:
        s.execute(update(Study).where(Study.id == study_id).values(baseline=value))
    return value
