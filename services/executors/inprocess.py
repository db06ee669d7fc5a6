"""The in-process executor: real payloads run in this process, delivered as a test scripts them.

For tests of scheduling rules (retries, duplicates, late and superseded outcomes,
adoption) without processes or timing: every task runs ``worker.evaluate.run_payload``
(the real simulator) when it is delivered, unless the test scripted something else for
one of its keys. Nothing is faked but the transport.

Scripting: ``script(key, *fates)`` queues what happens to the next dispatches carrying
``key``, one fate per dispatch (then the default, ``OK``); ``script_if(match, *fates)``
does the same for every item ``match(item)`` accepts (for keys not known in advance, such
as the trial ids of a study not yet asked):

- ``OK``: delivered at the next ``poll``;
- ``Fail(error, repeat=0)``: delivered as an error outcome for every item of the task (as
  when a worker raises), and ``repeat`` times more, one per following poll (an error that
  reaches the scheduler again after it re-sent the item: a superseded dispatch);
- ``LOSE``: never delivered (a worker killed, a broker restarted);
- ``HOLD``: kept until the test calls ``release(task_id, error=None)``, which makes
  late and superseded outcomes (deliver a dispatch after the scheduler re-sent it);
- ``DUPLICATE``: delivered twice at the next poll and once more at the one after.

A task carrying several scripted keys takes the first non-OK fate (items of one
task share their fate, like a chunk on a worker). ``on_submit(task)``, if set, is called
after each task is sent, so a test can act at a precise point (release a held task once
its re-dispatch is out). Executors built on one ``Broker``
share their sent tasks, so a second instance (a restarted scheduler) can ``adopt``
what the first sent and still holds, as the Celery executor does.
"""

from __future__ import annotations

import itertools
import time
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

from services.executors.base import EVALUATION, Executor, Item, Outcome

WORKER = "inprocess"
"""The ``worker`` name of every outcome of this executor."""


class Fate(Enum):
    """What happens to a dispatch (see the module docstring)."""

    OK = "ok"
    LOSE = "lose"
    HOLD = "hold"
    DUPLICATE = "duplicate"


@dataclass(frozen=True)
class Fail:
    """A scripted error outcome with message ``error``."""

    error: str = "scripted failure"
    repeat: int = 0


OK, LOSE, HOLD, DUPLICATE = Fate.OK, Fate.LOSE, Fate.HOLD, Fate.DUPLICATE
FateLike = Fate | Fail


def _copies(fate: FateLike) -> list[int]:
    """How many copies of a task's outcomes each poll reports, poll by poll."""
    if fate is DUPLICATE:
        return [2, 1]
    if isinstance(fate, Fail):
        return [1] * (1 + fate.repeat)
    return [1]


@dataclass
class SentTask:
    """One task as sent: its id, items, product and fate; ``delivered`` counts the polls that reported it."""

    task_id: str
    scenario: dict[str, Any]
    items: list[Item]
    product: str
    fate: FateLike
    delivered: int = 0
    results: list[dict[str, Any]] | None = None

    @property
    def keys(self) -> list[str]:
        """The keys of the items, in order."""
        return [key for key, _, _ in self.items]


@dataclass
class Broker:
    """The tasks sent by every executor built on it, by id (the stand-in for Redis)."""

    tasks: dict[str, SentTask] = field(default_factory=dict)
    scripts: dict[str, deque[FateLike]] = field(default_factory=dict)
    matchers: list[tuple[Callable[[Item], bool], deque[FateLike]]] = field(default_factory=list)
    ids: Iterable[int] = field(default_factory=itertools.count)


class InProcessExecutor(Executor):
    """Run payloads in this process and deliver them as scripted.

    Args:
        chunk_size: the largest number of candidates per task.
        parallelism: sets where chunks taper (``taper_sizes``), as for the real executors.
        taper: False for equal chunks.
        broker: share sent tasks with other instances (for ``adopt``); default a private one.
        adopts: whether ``adopt`` finds the broker's tasks (True, like Celery) or none
            (False, like the local pool).
        default: the fate of dispatches nothing was scripted for (e.g. ``HOLD``: a fleet
            that takes work but never finishes while this instance lives).
    """

    name = "inprocess"

    def __init__(
        self,
        chunk_size: int = 8,
        parallelism: int = 1,
        *,
        taper: bool = True,
        broker: Broker | None = None,
        adopts: bool = True,
        default: FateLike = Fate.OK,
    ) -> None:
        super().__init__(chunk_size, parallelism, taper=taper)
        self.broker = broker or Broker()
        self.adopts = adopts
        self.default = default
        self._tracked: dict[str, SentTask] = {}
        self.sent: list[SentTask] = []
        """Every task this instance sent, in order (for assertions on chunking and retries)."""
        self.on_submit: Callable[[SentTask], None] | None = None

    # ------------------------------------------------------------------ scripting
    def script(self, key: str, *fates: FateLike) -> None:
        """Queue the fates of the next dispatches of ``key``, one per dispatch."""
        self.broker.scripts.setdefault(key, deque()).extend(fates)

    def script_if(self, match: Callable[[Item], bool], *fates: FateLike) -> None:
        """Queue fates for the next dispatches of every item ``match`` accepts (per key)."""
        self.broker.matchers.append((match, deque(fates)))

    def release(self, task_id: str, *, error: str | None = None) -> None:
        """Let a held task be delivered at the next poll: its real results, or ``error``."""
        task = self.broker.tasks[task_id]
        if task.fate is not HOLD:
            raise ValueError(f"task {task_id} is not held")
        task.fate = Fail(error) if error is not None else OK

    def task_of(self, key: str) -> SentTask:
        """The last task this instance sent carrying ``key``."""
        for task in reversed(self.sent):
            if key in task.keys:
                return task
        raise KeyError(key)

    # ------------------------------------------------------------------ the contract
    def submit(
        self,
        scenario: dict[str, Any],
        items: Sequence[Item],
        chunk_size: int | None = None,
        *,
        product: str = EVALUATION,
    ) -> dict[str, str]:
        assigned: dict[str, str] = {}
        for chunk in self.chunks(items, chunk_size, product):
            task_id = f"inproc-{next(self.broker.ids)}"  # type: ignore[call-overload]
            fate: FateLike = OK
            for item in chunk:
                scripted = self._next_fate(item)
                if fate is OK:
                    fate = scripted
            task = SentTask(task_id, scenario, list(chunk), product, fate)
            self.broker.tasks[task_id] = task
            self._tracked[task_id] = task
            self.sent.append(task)
            assigned.update(dict.fromkeys(task.keys, task_id))
            if self.on_submit is not None:
                self.on_submit(task)
        return assigned

    def _next_fate(self, item: Item) -> FateLike:
        """Pop the scripted fate of this dispatch of ``item`` (per key first, then by match)."""
        key = item[0]
        queue = self.broker.scripts.get(key)
        if queue:
            return queue.popleft()
        for match, fates in self.broker.matchers:
            if match(item):
                # A matcher scripts each matching key separately: copy its fates on first use.
                own = self.broker.scripts.setdefault(key, deque(fates))
                if own:
                    return own.popleft()
        return self.default

    def poll(self, timeout: float) -> list[Outcome]:
        out: list[Outcome] = []
        for task_id, task in list(self._tracked.items()):
            if task.fate in (LOSE, HOLD):
                continue
            copies = _copies(task.fate)
            if task.delivered < len(copies):
                for _ in range(copies[task.delivered]):
                    out.extend(self._outcomes(task))
                task.delivered += 1
            if task.delivered >= len(_copies(task.fate)):
                del self._tracked[task_id]
        if not out and self._tracked and timeout > 0:
            time.sleep(timeout)  # like a real executor waiting for work that is not done yet
        return out

    def _outcomes(self, task: SentTask) -> list[Outcome]:
        if isinstance(task.fate, Fail):
            return self._deliver_error(task)
        if task.results is None:
            from worker.evaluate import run_payload

            try:
                task.results = run_payload(
                    task.scenario, [g for _, g, _ in task.items], [s for _, _, s in task.items], task.product
                )
            except Exception as exc:  # a payload that raises, as on a worker: one error per item
                task.fate = Fail(f"{type(exc).__name__}: {exc}")
                return self._deliver_error(task)
        return [
            Outcome(key, task.task_id, result=r, worker=WORKER)
            for key, r in zip(task.keys, task.results, strict=True)
        ]

    @staticmethod
    def _deliver_error(task: SentTask) -> list[Outcome]:
        assert isinstance(task.fate, Fail)
        return [Outcome(key, task.task_id, error=task.fate.error, worker=WORKER) for key in task.keys]

    def adopt(self, tasks: dict[str, list[str]]) -> set[str]:
        """Track the broker's tasks among ``tasks`` that are not yet delivered (and are not lost)."""
        if not self.adopts:
            return set()
        found: set[str] = set()
        for task_id in tasks:
            task = self.broker.tasks.get(task_id)
            if task is not None and task.fate is not LOSE and task.delivered == 0:
                self._tracked[task_id] = task
                found.add(task_id)
        return found

    def forget(self, task_ids: Iterable[str]) -> None:
        for task_id in task_ids:
            self._tracked.pop(task_id, None)

    @property
    def outstanding(self) -> int:
        return len(self._tracked)

    def close(self) -> None:
        self._tracked.clear()
