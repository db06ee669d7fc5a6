"""The worker task: ``evaluate_batch(scenario, gains, seeds, product) -> list[dict]`` (contracts.md).

A thin task: JSON in, one result of ``product`` per candidate out (``worker.evaluate``), no
database. ``product`` defaults to ``evaluation``, so a message sent before products existed
(and adopted by a restarted scheduler) still runs.
"""

from __future__ import annotations

import os
from typing import Any

from celery import Task

from worker.app import TASK_NAME, app
from worker.evaluate import EVALUATION, run_payload

DELIVERY_KEY = "hushtune:deliveries:{task_id}"


class RedeliveryLimit(RuntimeError):
    """The batch was delivered more often than ``HUSHTUNE_MAX_DELIVERIES`` (it kills workers)."""


def _count_delivery(task: Task) -> int:
    """Count this delivery of the task in Redis (the result backend's pooled client).

    The count survives worker deaths, so a batch that keeps killing workers is
    recognized on its next delivery. (A fresh broker connection per task would cost
    about 15 ms; the backend's client is already connected.)
    """
    try:
        client = task.app.backend.client
        key = DELIVERY_KEY.format(task_id=task.request.id)
        pipe = client.pipeline()
        pipe.incr(key)
        pipe.expire(key, 86_400)
        n, _ = pipe.execute()
        return int(n)
    except Exception:  # a non-Redis backend or a hiccup: never block the work on the counter
        return 1


@app.task(name=TASK_NAME, bind=True)
def evaluate_batch(
    self: Task,
    scenario: dict[str, Any],
    gains: list[list[float]],
    seeds: list[int],
    product: str = EVALUATION,
) -> list[dict]:
    """Simulate candidates ``gains`` (B x 15) with ``seeds`` (B) on ``scenario``; see contracts.md.

    Returns:
        One result of ``product`` per candidate (``worker.evaluate.run_payload``).

    Raises:
        RedeliveryLimit: this batch already killed workers too often; it is failed, not requeued.
    """
    cap = int(os.environ.get("HUSHTUNE_MAX_DELIVERIES", "3"))
    deliveries = _count_delivery(self)
    if deliveries > cap:
        raise RedeliveryLimit(f"batch delivered {deliveries} times (cap {cap}); giving up")
    return run_payload(scenario, gains, seeds, product)
