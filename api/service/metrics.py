"""Numbers for `/metrics`, read from the study tables without scanning trials.

Counts of trials come from the per-study counters (`n_complete`, `n_failed`); the queue depth counts
unfinished trials of running studies only, through the `(study_id, status)` index, so the scrape
stays cheap with millions of stored trials.
"""

from __future__ import annotations

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from api.prometheus import Family
from api.service.trials import status_in
from services.store.models import STUDY_STATUSES, ControllerEvaluation, Study, Trial


def metrics_families(session: Session) -> list[Family]:
    """The metric families of the service, read in one transaction."""
    by_status = dict(session.execute(select(Study.status, func.count()).group_by(Study.status)).all())
    complete, failed = session.execute(
        select(func.coalesce(func.sum(Study.n_complete), 0), func.coalesce(func.sum(Study.n_failed), 0))
    ).one()
    running = session.execute(
        select(Study.id, Study.n_complete, Study.n_failed, Study.active_seconds).where(
            Study.status == "running"
        )
    ).all()
    rate = sum((r.n_complete + r.n_failed) / r.active_seconds for r in running if (r.active_seconds or 0) > 0)
    queued = 0
    if running:
        queued = session.scalar(
            select(func.count())
            .select_from(Trial)
            .where(Trial.study_id.in_([r.id for r in running]), status_in("pending", "running"))
        )
    evals = dict(
        session.execute(
            select(ControllerEvaluation.status, func.count()).group_by(ControllerEvaluation.status)
        ).all()
    )
    return [
        Family(
            "hushtune_studies",
            "Studies by status.",
            "gauge",
            [({"status": s}, float(by_status.get(s, 0))) for s in STUDY_STATUSES],
        ),
        Family(
            "hushtune_trials_completed_total", "Trials completed (all studies).", "counter", [({}, complete)]
        ),
        Family("hushtune_trials_failed_total", "Trials recorded as failed.", "counter", [({}, failed)]),
        Family(
            "hushtune_evaluations_per_second",
            "Evaluations per active second, summed over running studies.",
            "gauge",
            [({}, rate)],
        ),
        Family(
            "hushtune_queue_depth",
            "Trials of running studies waiting for or in evaluation.",
            "gauge",
            [({}, float(queued or 0))],
        ),
        Family(
            "hushtune_controller_evaluations",
            "Controller evaluations by status.",
            "gauge",
            [({"status": s}, float(evals.get(s, 0))) for s in ("queued", "running", "complete", "failed")],
        ),
        Family(
            "hushtune_studies_failed_total",
            "Studies that ended failed.",
            "counter",
            [({}, float(by_status.get("failed", 0)))],
        ),
    ]
