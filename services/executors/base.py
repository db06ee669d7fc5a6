"""The executor contract: run evaluation batches somewhere and hand back per-trial outcomes.

Contract:
- ``submit(scenario, items)`` queues candidates ``(trial_id, gains, seed)``,
  split into chunks of at most ``chunk_size`` that taper towards the end of
  the batch (``taper_sizes``), and returns ``{trial_id: task_id}``; it never
  blocks on the evaluation itself.
- ``poll(timeout)`` returns the outcomes that finished since the last call
  (waiting at most ``timeout`` seconds for the first one). An outcome is an
  evaluation dict (``Evaluation.to_dict()``) or an error string; a chunk that
  raised yields one error outcome per trial in it.
- ``adopt(tasks)`` takes over tasks another scheduler process sent (their ids
  come from the trials table) and reports their outcomes like its own; it
  returns the ids it could find still queued, running or finished. A restarted
  scheduler thus collects a generation that kept running without it instead of
  sending it again. Executors whose work dies with their process adopt nothing.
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


def taper_sizes(n: int, chunk_size: int, parallelism: int) -> list[int]:
    """Chunk sizes for ``n`` candidates: at most ``chunk_size``, shrinking towards the end.

    Guided self-scheduling (Polychronopoulos & Kuck, 1987): each chunk takes the
    remaining work divided by ``parallelism``, capped at ``chunk_size``. A generation
    ends when its slowest worker does; with equal chunks the worker that draws the
    last one leaves the others idle for up to a whole chunk (8 missions, ~0.2 s, about
    a quarter of a 64-candidate generation on two workers). Tapered, the last chunks hold
    one or two missions, while the first ones stay large, so the number of tasks (each
    costs a broker round trip) grows by only about log2(chunk_size). Workers take
    chunks in queue order (FIFO, prefetch 1), big ones first.
    """
    if chunk_size < 1 or parallelism < 1:
        raise ValueError("chunk_size and parallelism must be >= 1")
    sizes: list[int] = []
    left = n
    while left > 0:
        size = min(chunk_size, -(-left // parallelism))
        sizes.append(size)
        left -= size
    return sizes


class Executor(ABC):
    """Runs evaluation chunks; see the module docstring for the contract.

    Args:
        chunk_size: the largest number of candidates per task.
        parallelism: how many tasks run at once (pool size, or the fleet's worker
            processes); it sets where the chunks start to shrink (``taper_sizes``).
        taper: False for equal chunks of ``chunk_size`` (one task per call when the
            batch fits in one chunk).
    """

    name: str = ""
    adopts: bool = False
    """Whether ``adopt`` can find another process's tasks (so their ids are worth storing)."""

    def __init__(self, chunk_size: int = 8, parallelism: int = 1, *, taper: bool = True) -> None:
        if chunk_size < 1:
            raise ValueError(f"chunk_size must be >= 1, got {chunk_size}")
        if parallelism < 1:
            raise ValueError(f"parallelism must be >= 1, got {parallelism}")
        self.chunk_size = chunk_size
        self.parallelism = parallelism
        self.taper = taper

    def chunks(self, items: Sequence[Item], chunk_size: int | None) -> list[list[Item]]:
        """Split ``items`` into tapered chunks of at most ``chunk_size`` (default ``self.chunk_size``)."""
        cap = chunk_size or self.chunk_size
        n = len(items)
        if self.taper:
            sizes = taper_sizes(n, cap, self.parallelism)
        else:
            sizes = [min(cap, n - i) for i in range(0, n, cap)]
        out: list[list[Item]] = []
        start = 0
        for size in sizes:
            out.append(list(items[start : start + size]))
            start += size
        return out

    @abstractmethod
    def submit(
        self, scenario: dict[str, Any], items: Sequence[Item], chunk_size: int | None = None
    ) -> dict[int, str]:
        """Queue ``items``; return the task id each trial was sent in."""

    @abstractmethod
    def poll(self, timeout: float) -> list[Outcome]:
        """Outcomes finished since the last call, waiting up to ``timeout`` s for the first."""

    def adopt(self, tasks: dict[str, list[int]]) -> set[str]:
        """Track tasks sent by an earlier process (task id -> its trial ids); return those found.

        The default finds none: a process pool's work dies with the scheduler that owned it.
        """
        return set()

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
