"""The service's numbers (``services.store.queries.service_counts``) as Prometheus families."""

from __future__ import annotations

from api.prometheus import Family
from hushtune.names import EvaluationStatus, StudyStatus
from services.store.queries import ServiceCounts


def metrics_families(counts: ServiceCounts) -> list[Family]:
    """The metric families of ``/metrics``, one sample per status even when it is 0."""
    return [
        Family(
            "hushtune_studies",
            "Studies by status.",
            "gauge",
            [({"status": s}, float(counts.studies.get(s, 0))) for s in StudyStatus],
        ),
        Family(
            "hushtune_trials_completed_total",
            "Trials completed (all studies).",
            "counter",
            [({}, counts.trials_complete)],
        ),
        Family(
            "hushtune_trials_failed_total",
            "Trials recorded as failed.",
            "counter",
            [({}, counts.trials_failed)],
        ),
        Family(
            "hushtune_evaluations_per_second",
            "Evaluations per active second, summed over running studies.",
            "gauge",
            [({}, counts.evaluations_per_s)],
        ),
        Family(
            "hushtune_queue_depth",
            "Trials of running studies waiting for or in evaluation.",
            "gauge",
            [({}, float(counts.queue_depth))],
        ),
        Family(
            "hushtune_controller_evaluations",
            "Controller evaluations by status.",
            "gauge",
            [({"status": s}, float(counts.evaluations.get(s, 0))) for s in EvaluationStatus],
        ),
        Family(
            "hushtune_studies_failed_total",
            "Studies that ended failed.",
            "counter",
            [({}, float(counts.studies.get(StudyStatus.FAILED, 0)))],
        ),
    ]
