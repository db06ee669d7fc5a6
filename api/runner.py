"""Background runner of controller evaluations, on the same executors as studies.

A thread claims `queued` evaluations one at a time (a compare-and-set on the status, so several API
processes can run it against one database), sends its seeds to an executor of its own (the local
pool or Celery, as `HUSHTUNE_EXECUTOR` says), writes the mean of every term and metric over the
seeds, and adds the mean SPL at the receivers from the first seed's ground noise map. An
evaluation whose outcomes do not come back within the batch deadline, or that errors, ends `failed`
with the reason; one left `running` by a process that died is queued again after the deadline.
"""

from __future__ import annotations

import datetime as dt
import logging
import threading
import time
from typing import Any

from sqlalchemy import select, update

from api.settings import ApiSettings
from services.store.db import Store, StoreError
from services.store.models import METRIC_NAMES, TERM_NAMES, Controller, ControllerEvaluation

log = logging.getLogger("hushtune.api.runner")


def make_executor(settings: ApiSettings, workers: int = 1) -> Any:
    """The executor the settings name (a local pool of `workers`, or the Celery fleet)."""
    from services.executors import make_executor as make

    return make(settings, workers=workers)


def _mean(values: list[Any]) -> float | None:
    vals = [float(v) for v in values if v is not None]
    return sum(vals) / len(vals) if vals else None


def aggregate(evaluations: list[dict[str, Any]]) -> dict[str, Any]:
    """Column values of an evaluation row: the mean over seeds of cost, each term and each metric."""
    cols: dict[str, Any] = {"cost": _mean([e["cost"] for e in evaluations])}
    for t in TERM_NAMES:
        cols[t] = _mean([e.get("terms", {}).get(t) for e in evaluations])
    for m in METRIC_NAMES:
        cols[m] = _mean([e.get("metrics", {}).get(m) for e in evaluations])
    for m in ("waypoints_reached", "n_waypoints", "vinf_clamped_steps"):
        if cols[m] is not None:
            cols[m] = round(cols[m])
    raw_keys = set().union(*(e.get("raw", {}).keys() for e in evaluations))
    cols["raw_terms"] = {k: _mean([e.get("raw", {}).get(k) for e in evaluations]) for k in sorted(raw_keys)}
    aborts = [e.get("abort_reason") for e in evaluations if e.get("abort_reason")]
    cols["abort_reason"] = aborts[0] if aborts else None
    cols["eval_wall_time_s"] = sum(float(e.get("wall_time_s") or 0.0) for e in evaluations)
    return cols


class EvaluationRunner:
    """Runs queued controller evaluations in a background thread.

    Args:
        store: the database.
        settings: executor choice, batch deadline.
        executor: an executor to use (tests); default made from the settings on first use.
    """

    def __init__(self, store: Store, settings: ApiSettings, executor: Any | None = None) -> None:
        self.store = store
        self.settings = settings
        self._executor = executor
        self._own_executor = executor is None
        self._stop = threading.Event()
        self._wake = threading.Event()
        self._thread: threading.Thread | None = None
        self._last_sweep = -1e18

    def start(self) -> None:
        self._thread = threading.Thread(target=self._loop, name="hushtune-evaluations", daemon=True)
        self._thread.start()

    def wake(self) -> None:
        """Look for work now (called after an evaluation is queued)."""
        self._wake.set()

    def stop(self, timeout: float = 10.0) -> None:
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout)
        if self._executor is not None and self._own_executor:
            self._executor.close()
            self._executor = None

    # ------------------------------------------------------------------ loop
    def _loop(self) -> None:
        while not self._stop.is_set():
            try:
                self._requeue_stale()
                claimed = self._claim()
            except StoreError as exc:
                log.warning("evaluation runner: database unavailable (%s)", exc)
                claimed = None
            if claimed is None:
                self._wake.wait(1.0)
                self._wake.clear()
                continue
            try:
                self.run_one(*claimed)
            except Exception as exc:
                log.exception("evaluation %s failed", claimed[0])
                self._finish(claimed[0], error=f"{type(exc).__name__}: {exc}"[:4000])

    def _requeue_stale(self) -> None:
        now = time.monotonic()
        if now - self._last_sweep < 30.0:
            return
        self._last_sweep = now
        cutoff = time.time() - 2 * self.settings.batch_deadline_s
        with self.store.transaction(write=True) as s:
            running = s.scalars(select(ControllerEvaluation).where(ControllerEvaluation.status == "running"))
            for row in running:
                # A runner that died leaves its claim behind; claims carry their time (epoch seconds).
                if float((row.indicators or {}).get("claimed_at", 0.0)) < cutoff:
                    row.status = "queued"

    def _claim(self) -> tuple[int, dict[str, Any], list[float], list[int]] | None:
        with self.store.transaction(write=True) as s:
            row = s.scalar(
                select(ControllerEvaluation)
                .where(ControllerEvaluation.status == "queued")
                .order_by(ControllerEvaluation.id)
                .limit(1)
            )
            if row is None:
                return None
            won = s.execute(
                update(ControllerEvaluation)
                .where(ControllerEvaluation.id == row.id, ControllerEvaluation.status == "queued")
                .values(status="running", indicators={**(row.indicators or {}), "claimed_at": time.time()})
            ).rowcount
            if not won:
                return None
            gains = s.scalar(select(Controller.gains).where(Controller.id == row.controller_id))
            seeds = [int(v) for v in (row.indicators or {}).get("seeds", [row.seed])]
            return row.id, dict(row.scenario), list(gains or []), seeds

    def run_one(self, eval_id: int, scenario: dict[str, Any], gains: list[float], seeds: list[int]) -> None:
        """Evaluate one claimed evaluation on the executor and write its results."""
        if self._executor is None:
            self._executor = make_executor(self.settings)
        items = [(f"eval:{eval_id}:{k}", list(gains), int(seed)) for k, seed in enumerate(seeds)]
        assigned = self._executor.submit(scenario, items)
        results: dict[int, dict[str, Any]] = {}
        errors: list[str] = []
        deadline = time.monotonic() + self.settings.batch_deadline_s
        while (
            len(results) + len(errors) < len(items)
            and time.monotonic() < deadline
            and not self._stop.is_set()
        ):
            for out in self._executor.poll(timeout=0.5):
                if not out.key.startswith(f"eval:{eval_id}:"):
                    continue
                if out.result is not None:
                    results[int(out.key.rsplit(":", 1)[1])] = out.result
                else:
                    errors.append(out.error or "unknown error")
        if errors or len(results) < len(items):
            self._executor.forget(set(assigned.values()))
            reason = errors[0] if errors else "no result before the batch deadline"
            self._finish(eval_id, error=reason)
            return
        ordered = [results[k] for k in range(len(seeds))]
        cols = aggregate(ordered)
        extra: dict[str, Any] = {
            "per_seed": [
                {"seed": seeds[k], "cost": float(e["cost"]), "abort_reason": e.get("abort_reason")}
                for k, e in enumerate(ordered)
            ],
            "mean_waypoints_reached": _mean([e.get("metrics", {}).get("waypoints_reached") for e in ordered]),
        }
        extra["mean_spl_receivers_db"] = self._receivers_spl(eval_id, seeds[0])
        self._finish(eval_id, cols=cols, extra=extra)

    def _receivers_spl(self, eval_id: int, seed: int) -> float | None:
        """Mean SPL at receivers of the first seed's flight (None if the noise map is unavailable)."""
        try:
            from api.service.evaluations import compute_noise_map, receivers_spl

            with self.store.transaction() as s:
                row = s.get(ControllerEvaluation, eval_id)
                gains = s.scalar(select(Controller.gains).where(Controller.id == row.controller_id))
            return receivers_spl(compute_noise_map(row, list(gains), seed))
        except Exception as exc:
            log.warning("evaluation %s: no noise map (%s)", eval_id, exc)
            return None

    def _finish(
        self,
        eval_id: int,
        *,
        cols: dict[str, Any] | None = None,
        extra: dict[str, Any] | None = None,
        error: str | None = None,
    ) -> None:
        with self.store.transaction(write=True) as s:
            row = s.get(ControllerEvaluation, eval_id)
            if row is None or row.status not in ("running", "queued"):
                return
            if error is not None:
                row.status = "failed"
                row.error = error
            else:
                for k, v in (cols or {}).items():
                    setattr(row, k, v)
                row.indicators = {**(row.indicators or {}), **(extra or {})}
                row.status = "complete"
            row.completed_at = dt.datetime.now(dt.UTC)
