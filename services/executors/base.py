"""The executor contract: run simulation tasks somewhere and hand back per-item outcomes.

Contract:
- ``submit(scenario, items, chunk_size, product=...)`` queues items ``(key, gains, seed)``
  whose keys are opaque strings chosen by the caller (the scheduler uses ``trial:<id>`` and
  ``baseline:<study id>``, other work sources their own prefix), and returns
  ``{key: task_id}``; it never blocks on the work itself. The items of one call share a
  product: ``evaluation`` (``Evaluation.to_dict()``, in chunks of at most ``chunk_size``
  that taper towards the end of the batch, ``taper_sizes``) or ``flight`` (evaluation,
  trace and noise map, ``worker.evaluate.flight_payload``; one item per task).
- ``poll(timeout)`` returns the outcomes that finished since the last call (waiting at
  most ``timeout`` seconds for the first one). An outcome carries a result dict or an
  error string; a task that raised yields one error outcome per item in it.
- ``adopt(tasks)`` takes over tasks another scheduler process sent (their ids come from
  the database) and reports their outcomes like its own; it returns the ids it could find
  still queued, running or finished. A restarted scheduler thus collects a generation
  that kept running without it instead of sending it again. Executors whose work dies
  with their process adopt nothing.
- ``forget(task_ids)`` stops tracking exactly those tasks; one executor is shared by the
  scheduler and its work sources, so nobody forgets what it did not send. ``close()``
  drops everything.
- An executor may lose work (a worker killed, a broker restarted): it then simply never
  reports it. The caller owns deadlines and retries, so executors stay stateless and an
  outcome may also arrive twice or late.
- Every executor calls ``worker.evaluate.run_payload``, so all paths return identical
  results for identical input.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from hushtune.names import Product

EVALUATION = Product.EVALUATION
FLIGHT = Product.FLIGHT
PRODUCTS: tuple[str, ...] = tuple(Product)

Item = tuple[str, list[float], int]
"""One candidate: (caller's key, 15 gains, seed)."""


@dataclass(frozen=True)
class Outcome:
    """The outcome of one item: exactly one of ``result`` and ``error`` is set."""

    key: str
    task_id: str
    result: dict[str, Any] | None = None
    error: str | None = None
    worker: str | None = None


def check_product(product: str) -> str:
    """Return ``product`` if it is known.

    Raises:
        ValueError: an unknown product, naming the known ones.
    """
    if product not in PRODUCTS:
        raise ValueError(f"product: unknown product {product!r}; use one of {', '.join(PRODUCTS)}")
    return product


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
    items_submitted: int
    """Items handed to ``submit`` so far (every dispatch of every key, whatever its product): what
    this executor was asked to simulate, e.g. to check that cache hits never reach it."""

    def __init__(self, chunk_size: int = 8, parallelism: int = 1, *, taper: bool = True) -> None:
        if chunk_size < 1:
            raise ValueError(f"chunk_size must be >= 1, got {chunk_size}")
        if parallelism < 1:
            raise ValueError(f"parallelism must be >= 1, got {parallelism}")
        self.chunk_size = chunk_size
        self.parallelism = parallelism
        self.taper = taper
        self.items_submitted = 0

    def chunks(
        self, items: Sequence[Item], chunk_size: int | None, product: str = EVALUATION
    ) -> list[list[Item]]:
        """Split ``items`` into tapered chunks of at most ``chunk_size`` (default ``self.chunk_size``).

        Flights go one per task: each is a whole logged mission plus a noise map (seconds of
        work and a result of megabytes), so batching them gains nothing and delays the first.
        Every ``submit`` splits its items here, which counts them in ``items_submitted``.

        Raises:
            ValueError: an unknown product.
        """
        flights = check_product(product) == FLIGHT
        self.items_submitted += len(items)
        if flights:
            return [[item] for item in items]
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
        self,
        scenario: dict[str, Any],
        items: Sequence[Item],
        chunk_size: int | None = None,
        *,
        product: str = EVALUATION,
    ) -> dict[str, str]:
        """Queue ``items`` (one product); return the task id each key was sent in."""

    @abstractmethod
    def poll(self, timeout: float) -> list[Outcome]:
        """Outcomes finished since the last call, waiting up to ``timeout`` s for the first."""

    def adopt(self, tasks: dict[str, list[str]]) -> set[str]:
        """Track tasks sent by an earlier process (task id -> its keys, in order); return those found.

        The default finds none: a process pool's work dies with the scheduler that owned it.
        """
        return set()

    @abstractmethod
    def forget(self, task_ids: Iterable[str]) -> None:
        """Stop tracking these tasks (unknown ids are ignored); their outcomes are never reported."""

    @property
    @abstractmethod
    def outstanding(self) -> int:
        """Number of tasks submitted and not yet reported or forgotten."""

    def capacity(self) -> int:
        """How many tasks the workers can run at once now (an asynchronous study keeps them busy).

        The default is ``parallelism`` (a local pool's size); a fleet measures its workers.
        """
        return self.parallelism

    @property
    def ready(self) -> bool:
        """Whether the simulator is loaded where tasks run (a local pool's warm-up is over).

        The scheduler waits for it before it acquires a study, so loading (or, with a cold
        cache, compiling) the simulator never counts as a study's active time. Remote workers
        load theirs at their own start: True.
        """
        return True

    def close(self) -> None:  # noqa: B027 - optional hook
        """Forget every task and release processes and connections."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
