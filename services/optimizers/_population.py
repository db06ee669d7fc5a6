"""Shared bookkeeping of the generational methods (GA, PSO, GWO).

The population ``self.pop`` (float[N, d], unit box) is handed out slot by slot:
``ask(n)`` takes the next ``n`` slots of the current generation and, when the
generation is used up, builds the next one from whatever has been told so far
(results still outstanding count as not yet known; they update the personal
bests / leaders when they arrive). A scheduler that asks one population per
step, as ours does, sees the textbook synchronous algorithm. Tags are
``(generation, slot)``.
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
        self._init_population()

    def _init_population(self) -> None:
        """Extra per-algorithm state after the initial population is drawn."""

    def _advance(self) -> None:
        """Build generation ``self.generation + 1`` in ``self.pop`` and refill ``self._queue``."""
        raise NotImplementedError

    def _ask(self, n: int) -> tuple[np.ndarray, np.ndarray]:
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
        return {"pop": encode_array(self.pop), "generation": self.generation, "queue": list(self._queue)}

    def _pop_load(self, d: dict[str, Any]) -> None:
        self.pop = decode_array(d["pop"])
        self.generation = int(d["generation"])
        self._queue = [int(i) for i in d["queue"]]
