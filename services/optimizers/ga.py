"""Generational genetic algorithm (paper Eq. 18-20; Goldberg 1988).

Defaults from Table E.8: population 30, crossover rate 0.8, mutation rate 0.1
(per gene), elitism 0.1 (the best 10 %, at least one, copied unchanged and not
re-evaluated). Operators (paper's first, options second):

- ``selection``: ``"proportionate"`` (Eq. 18 with shifted fitness, see
  `services.optimizers._swarm.proportionate_probabilities`) or ``"tournament"``
  (``tournament_size`` entrants);
- ``crossover``: ``"arithmetic"`` (Eq. 19) or ``"single_point"``;
- ``mutation``: ``"gaussian"`` (Eq. 20, sigma = ``mutation_scale`` x the gene's
  range) or ``"uniform_reset"``.

The paper does not give sigma. ``mutation_scale`` defaults to 0.2: arithmetic
crossover contracts the population towards its mean, and with 0.1 the GA barely
beat random search on shifted 15-D Ackley in 3,000 evaluations (median 18.9 vs
19.8), while 0.2 reached 6.1 and stayed within a factor 2.5 of 0.1 on Sphere and
Rosenbrock (`benchmarks/optimizers.py` problems, 5 seeds).

Individuals not told by the time the next generation is built count as failed.

Asynchronous mode: a steady-state GA with tournament replacement (Syswerda, "A study of
reproduction in generational and steady-state genetic algorithms", FOGA 1991; replacement of
the loser of a reverse tournament as in Goldberg & Deb, FOGA 1991). The first ``population``
asks are the initial population; every later ask is one child (``selection`` of two parents
among the individuals told so far, ``crossover``, ``mutation``); when a child's result
arrives, it replaces the worst of ``tournament_size`` random individuals if it is better. An
initial individual's result fills its own slot. Tags: ``(0, slot)`` initial, ``(1, -1)`` child.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from hushtune.errors import FieldError
from services.optimizers._base import MAX_POPULATION, _check_number
from services.optimizers._codec import decode_array, encode_array
from services.optimizers._population import PopulationOptimizer
from services.optimizers._swarm import crossover, mutate, select_parents

_CHOICES = {
    "selection": ("proportionate", "tournament"),
    "crossover": ("arithmetic", "single_point"),
    "mutation": ("gaussian", "uniform_reset"),
}


class GeneticAlgorithm(PopulationOptimizer):
    """GA over the unit box."""

    algorithm = "ga"
    DEFAULTS: ClassVar[dict[str, Any]] = {
        "population": 30, "crossover_rate": 0.8, "mutation_rate": 0.1, "elitism": 0.1,
        "mutation_scale": 0.2, "selection": "proportionate", "crossover": "arithmetic",
        "mutation": "gaussian", "tournament_size": 3,
    }

    @classmethod
    def check_settings(cls, s: dict[str, Any]) -> None:
        super().check_settings(s)
        for key in ("crossover_rate", "mutation_rate"):
            _check_number(key, s[key], lo=0.0, hi=1.0)
        _check_number("elitism", s["elitism"], lo=0.0, hi=0.5)
        _check_number("mutation_scale", s["mutation_scale"], lo=0.0, hi=10.0, lo_open=True)
        _check_number("tournament_size", s["tournament_size"], lo=1, hi=MAX_POPULATION, integer=True)
        for key, options in _CHOICES.items():
            if s[key] not in options:
                raise FieldError(f"settings.{key}", f"must be one of {list(options)}, got {s[key]!r}")

    @property
    def n_elite(self) -> int:
        e = self.settings["elitism"]
        return 0 if e == 0 else max(1, round(e * self.settings["population"]))

    def _init_population(self) -> None:
        self.cost = np.full(self.pop.shape[0], np.inf)

    def _ask(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        if not self.asynchronous:
            return super()._ask(n)
        s = self.settings
        U = np.empty((n, self.dim))
        tags = np.zeros((n, 2), np.int64)
        for k in range(n):
            if self._ready and self._fresh[self._ready[0]]:
                slot = self._ready.pop(0)
                self._fresh[slot] = False
                U[k], tags[k] = self.pop[slot], (0, slot)
                continue
            par = select_parents(self.cost, 1, s["selection"], int(s["tournament_size"]), self.rng)
            c1, _ = crossover(self.pop[par[:, 0]], self.pop[par[:, 1]], s["crossover_rate"], s["crossover"],
                              self.rng)
            U[k] = mutate(c1, s["mutation_rate"], s["mutation_scale"], s["mutation"], self.rng)[0]
            tags[k] = (1, -1)
        return U, tags

    def _tell_async(self, U: np.ndarray, tags: np.ndarray, costs: np.ndarray) -> None:
        N = self.pop.shape[0]
        k = min(int(self.settings["tournament_size"]), N)
        for u, (kind, slot), c in zip(U, tags, costs, strict=True):
            if kind == 0:
                self.cost[slot] = c
                continue
            entrants = self.rng.choice(N, size=k, replace=False)
            loser = int(entrants[np.argmax(self.cost[entrants])])  # inf (not told, failed) loses first
            if c < self.cost[loser]:
                self.pop[loser] = u
                self.cost[loser] = c

    def _advance(self) -> None:
        s = self.settings
        N, e = self.pop.shape[0], self.n_elite
        order = np.argsort(self.cost, kind="stable")
        n_child = N - e
        n_pairs = (n_child + 1) // 2
        par = select_parents(self.cost, n_pairs, s["selection"], int(s["tournament_size"]), self.rng)
        c1, c2 = crossover(self.pop[par[:, 0]], self.pop[par[:, 1]], s["crossover_rate"], s["crossover"],
                           self.rng)
        children = np.concatenate([c1, c2])[:n_child] if n_child else np.zeros((0, self.dim))
        children = mutate(children, s["mutation_rate"], s["mutation_scale"], s["mutation"], self.rng)
        elite = order[:e]
        self.pop = np.concatenate([self.pop[elite], children])
        self.cost = np.concatenate([self.cost[elite], np.full(n_child, np.inf)])
        self.generation += 1
        self._queue = list(range(e, N))

    def _tell(self, U: np.ndarray, tags: np.ndarray, costs: np.ndarray) -> None:
        if self.asynchronous:
            self._tell_async(U, tags, costs)
            return
        for (gen, slot), c in zip(tags, costs, strict=True):
            if gen == self.generation:
                self.cost[slot] = c  # late results of older generations only update the best

    def _state(self) -> dict[str, Any]:
        return {**self._pop_state(), "cost": encode_array(self.cost)}

    def _load(self, d: dict[str, Any]) -> None:
        self._pop_load(d)
        self.cost = decode_array(d["cost"])
