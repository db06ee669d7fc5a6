"""Shared bookkeeping of the generational methods (GA, PSO, GWO).

The population ``self.pop`` (float[N, d], unit box) is handed out slot by slot:
``ask(n)`` takes the next ``n`` slots of the current generation and, when the
generation is used up, builds the next one from whatever has been told so far
(results still outstanding count as not yet known; they update the personal
bests / leaders when they arrive). A scheduler that asks one population per
step, as ours does, sees the textbook synchronous algorithm. Tags are
``(generation, slot)``.

Asynchronous mode (``mode="asynchronous"``, for a scheduler that tells each result as it
arrives and asks one replacement per result): there are no generations. The individual whose
result arrived first is the next to move (a FIFO of slots whose result is back); each move
starts from the slot's latest position and uses the memory (personal/global bests, leaders) as
told so far. This is the asynchronous parallel scheme of Koh, Schutte, Fregly, Haftka & George,
"Parallel asynchronous particle swarm optimization", Int. J. Numer. Meth. Eng. 67 (2006) 578-595,
which the PSO follows exactly and the GWO applies to its leader update. When more candidates
are in flight than there are individuals (a fleet larger than the population), a slot with no
result back yet is moved again from its latest position (the one with the fewest moves in
flight, lowest index first), so the fleet never waits for a particular individual. Tags are
``(0, slot)``. The GA overrides this with a steady-state scheme (``services.optimizers.ga``).
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from services.optimizers._base import MAX_POPULATION, Optimizer, _check_number
from services.optimizers._codec import decode_array, encode_array


class PopulationOptimizer(Optimizer):
    """Base of GA, PSO and GWO: ``settings.population`` individuals (>= 2)."""

    ALIASES: ClassVar[dict[str, str]] = {"swarm": "population", "wolves": "population", "pop": "population"}

    @classmethod
    def check_settings(cls, s: dict[str, Any]) -> None:
        _check_number("population", s["population"], lo=2, hi=MAX_POPULATION, integer=True)
        s["population"] = int(s["population"])

    def _init(self) -> None:
        N = self.settings["population"]
        self.pop = self.rng.random((N, self.dim))
        warm = self._consume_warm()
        if warm is not None:
            self.pop[0] = warm  # the paper injects the manual gains into the initial population
        self.generation = 0
        self._queue: list[int] = list(range(N))
        if self.asynchronous:
            self._ready: list[int] = list(range(N))
            self._fresh = np.ones(N, dtype=bool)
            self._inflight = np.zeros(N, dtype=np.int64)
        self._init_population()

    def _init_population(self) -> None:
        """Extra per-algorithm state after the initial population is drawn."""

    def _advance(self) -> None:
        """Build generation ``self.generation + 1`` in ``self.pop`` and refill ``self._queue``."""
        raise NotImplementedError

    def _move(self, slot: int) -> np.ndarray:
        """Asynchronous mode: move individual ``slot`` from its latest position (sets ``pop[slot]``)."""
        raise NotImplementedError

    def _ask_async(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        U = np.empty((n, self.dim))
        slots = np.empty(n, dtype=np.int64)
        for k in range(n):
            slot = self._ready.pop(0) if self._ready else int(np.argmin(self._inflight))
            if self._fresh[slot]:
                self._fresh[slot] = False
            else:
                self.pop[slot] = self._move(slot)
            U[k] = self.pop[slot]
            self._inflight[slot] += 1
            slots[k] = slot
        return U, np.stack([np.zeros(n, np.int64), slots], axis=1)

    def _told_async(self, tags: np.ndarray) -> None:
        """Asynchronous mode: the slots of ``tags`` have a result back (in tell order)."""
        for _, slot in tags:
            self._inflight[slot] = max(int(self._inflight[slot]) - 1, 0)
            self._ready.append(int(slot))

    def _ask(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        if self.asynchronous:
            return self._ask_async(n)
        rows: list[int] = []
        gens: list[int] = []
        while len(rows) < n:
            if not self._queue:
                self._advance()
            k = min(n - len(rows), len(self._queue))
            rows += self._queue[:k]
            gens += [self.generation] * k
            self._queue = self._queue[k:]
        idx = np.array(rows, dtype=np.int64)
        return self.pop[idx].copy(), np.stack([np.array(gens, np.int64), idx], axis=1)

    def _pop_state(self) -> dict[str, Any]:
        out: dict[str, Any] = {"pop": encode_array(self.pop), "generation": self.generation,
                               "queue": list(self._queue)}
        if self.asynchronous:
            out["async"] = {"ready": list(self._ready), "fresh": encode_array(self._fresh),
                            "inflight": encode_array(self._inflight)}
        return out

    def _pop_load(self, d: dict[str, Any]) -> None:
        self.pop = decode_array(d["pop"])
        self.generation = int(d["generation"])
        self._queue = [int(i) for i in d["queue"]]
        if self.asynchronous:
            a = d["async"]
            self._ready = [int(i) for i in a["ready"]]
            self._fresh = decode_array(a["fresh"]).astype(bool)
            self._inflight = decode_array(a["inflight"]).astype(np.int64)
