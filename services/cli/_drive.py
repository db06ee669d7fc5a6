"""Driving a study in this process: the progress line and the wait for a previous run's lease.

``tune`` (one study) and ``reproduce`` (every study of a campaign) share both, so a study is
driven the same way whichever command drives it.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any


def foreground_scheduler(store: Any, executor: Any, settings: Any, on_progress: Any = None) -> Any:
    """The scheduler a foreground command drives its studies with.

    A short lease (at most 10 s), so a study left by a killed command is taken up again soon, and
    ``pause_on_stop``: a signal pauses the study (the same command resumes it) instead of leaving it running.
    """
    from services.studies.scheduler import Scheduler

    return Scheduler(
        store,
        executor,
        lease_ttl_s=min(settings.lease_ttl_s, 10.0),
        batch_deadline_s=settings.batch_deadline_s,
        max_attempts=settings.max_attempts,
        chunk_size=settings.chunk_size,
        on_progress=on_progress,
        pause_on_stop=True,
    )


class ProgressBar:
    """A one-line progress display: evaluations, best cost, evaluations/s, failures (tqdm on stderr)."""

    def __init__(self, total: int | None, enabled: bool, label: str | None = None) -> None:
        self.bar: Any = None
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(
                total=total, desc=label, unit="eval", dynamic_ncols=True, file=sys.stderr, smoothing=0.1
            )

    def update(self, progress: Any) -> None:
        if self.bar is None:
            return
        self.bar.n = progress.n_done
        best = "-" if progress.best_cost is None else f"{progress.best_cost:.4g}"
        self.bar.set_postfix_str(f"best={best} {progress.evals_per_s:.1f} eval/s failed={progress.n_failed}")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def drive_until_done(store: Any, scheduler: Any, study_id: int, on_wait: Callable[[], None]) -> Any:
    """Drive ``study_id`` until it ends or a signal stops the scheduler; the last ``Driven``.

    A study still leased by a previous run (killed, or a live one) is retried every second until
    the lease expires; ``on_wait`` is called once, before the first wait. When another process
    finished or paused the study meanwhile, the answer is that study's status.
    """
    from hushtune.names import RUNNABLE_STUDY_STATUSES
    from services.store import queries
    from services.studies.scheduler import Driven

    waited = False
    while True:
        outcome = scheduler.drive(study_id)
        if outcome != Driven.NOT_ACQUIRED or scheduler.stop_event.is_set():
            return outcome
        with store.transaction() as s:
            current = queries.get_study(s, study_id)
            if current is None or current.status not in RUNNABLE_STUDY_STATUSES:
                return Driven(current.status) if current is not None else Driven.FAILED
        if not waited:
            on_wait()
            waited = True
        scheduler.stop_event.wait(1.0)
