"""The executor contract: run evaluation batches somewhere and hand back per-trial outcomes.

Contract:
- ``submit(scenario, items)`` queues candidates ``(trial_id, gains, seed)``,
  split into chunks of ``chunk_size``, and returns ``{trial_id: task_id}``;
  it never blocks on the evaluation itself.
- ``poll(timeout)`` returns the outcomes that finished since the last call
  (waiting at most ``timeout`` seconds for the first one). An outcome is an
  evaluation dict (``Evaluation.to_dict()``) or an error string; a chunk that
  raised yields one error outcome per trial in it.
- An executor may lose work (a worker killed, a broker restarted): it then
  simply never reports it. The scheduler owns deadlines and retries, so
  executors stay stateless and an outcome may also arrive twice or late.
- Every executor calls ``worker.evaluate.evaluate_payload``, so the local and
  the Celery paths return identical results for identical input.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

Item = tuple[int, list[float], int]
"""One candidate to evaluate: (trial id, 15 gains, seed)."""


@dataclass(frozen=True)
class Outcome:
    """The result of one candidate: exactly one of ``evaluation`` and ``error`` is set."""

    trial_id: int
    task_id: str
    evaluation: dict[str, Any] | None = None
    error: str | None = None
    worker: str | None = None


class Executor(ABC):
    """Runs evaluation chunks; see the module docstring for the contract."""

    name: str = ""

    def __init__(self, chunk_size: int = 4) -> None:
        if chunk_size < 1:
            raise ValueError(f"chunk_size must be >= 1, got {chunk_size}")
        self.chunk_size = chunk_size

    def chunks(self, items: Sequence[Item], chunk_size: int | None) -> list[list[Item]]:
        """Split ``items`` into chunks of at most ``chunk_size`` (default ``self.chunk_size``)."""
        size = chunk_size or self.chunk_size
        return [list(items[i : i + size]) for i in range(0, len(items), size)]

    @abstractmethod
    def submit(
        self, scenario: dict[str, Any], items: Sequence[Item], chunk_size: int | None = None
    ) -> dict[int, str]:
        """Queue ``items``; return the task id each trial was sent in."""

    @abstractmethod
    def poll(self, timeout: float) -> list[Outcome]:
        """Outcomes finished since the last call, waiting up to ``timeout`` s for the first."""

    @abstractmethod
    def forget(self, task_ids: Sequence[str] | None = None) -> None:
        """Stop tracking some (or all) outstanding tasks; their outcomes are never reported."""

    @property
    @abstractmethod
    def outstanding(self) -> int:
        """Number of tasks submitted and not yet reported or forgotten."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release processes and connections."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
