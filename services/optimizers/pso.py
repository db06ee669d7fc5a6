"""Particle swarm optimization (paper Eq. 21-22; Kennedy & Eberhart 1995).

Defaults from the paper's Table E.8: 30 particles, inertia 0.7, c1 = c2 = 1.5.
Velocities are clamped to ``v_max`` (0.2 of each coordinate's range) and
particles hitting a wall stop there in that coordinate (absorbing walls, see
`services.optimizers._swarm.pso_step`). Initial velocities are uniform in
``[-v_max, v_max]``.

Asynchronous mode: a particle moves (Eq. 21-22 on its own row, with the global best as told so
far) as soon as its result arrives (Koh et al. 2006, see ``services.optimizers._population``).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np

from services.optimizers._base import _check_number
from services.optimizers._codec import decode_array, decode_float, encode_array, encode_float
from services.optimizers._population import PopulationOptimizer
from services.optimizers._swarm import pso_step


class ParticleSwarm(PopulationOptimizer):
    """PSO with personal/global bests updated as results arrive."""

    algorithm = "pso"
    DEFAULTS: ClassVar[dict[str, Any]] = {
        "population": 30, "inertia": 0.7, "c1": 1.5, "c2": 1.5, "v_max": 0.2}

    @classmethod
    def check_settings(cls, s: dict[str, Any]) -> None:
        super().check_settings(s)
        _check_number("inertia", s["inertia"], lo=0.0, hi=1.0)
        _check_number("c1", s["c1"], lo=0.0, hi=10.0)
        _check_number("c2", s["c2"], lo=0.0, hi=10.0)
        _check_number("v_max", s["v_max"], lo=0.0, hi=1.0, lo_open=True)

    def _init_population(self) -> None:
        vm = self.settings["v_max"]
        self.vel = self.rng.uniform(-vm, vm, self.pop.shape)
        self.pbest = self.pop.copy()
        self.pbest_cost = np.full(self.pop.shape[0], math.inf)
        self.gbest: np.ndarray | None = None
        self.gbest_cost = math.inf

    def _advance(self) -> None:
        s = self.settings
        self.pop, self.vel = pso_step(self.pop, self.vel, self.pbest, self.gbest, s["inertia"], s["c1"],
                                      s["c2"], s["v_max"], self.rng)
        self.generation += 1
        self._queue = list(range(self.pop.shape[0]))

    def _move(self, slot: int) -> np.ndarray:
        s = self.settings
        i = slice(slot, slot + 1)
        x, v = pso_step(self.pop[i], self.vel[i], self.pbest[i], self.gbest, s["inertia"], s["c1"],
                        s["c2"], s["v_max"], self.rng)
        self.vel[slot] = v[0]
        return x[0]

    def _tell(self, U: np.ndarray, tags: np.ndarray, costs: np.ndarray) -> None:
        if self.asynchronous:
            self._told_async(tags)
        for u, (_, slot), c in zip(U, tags, costs, strict=True):
            if c < self.pbest_cost[slot]:
                self.pbest_cost[slot] = c
                self.pbest[slot] = u
            if c < self.gbest_cost:
                self.gbest_cost = float(c)
                self.gbest = u.copy()

    def _state(self) -> dict[str, Any]:
        return {**self._pop_state(), "vel": encode_array(self.vel), "pbest": encode_array(self.pbest),
                "pbest_cost": encode_array(self.pbest_cost),
                "gbest": None if self.gbest is None else encode_array(self.gbest),
                "gbest_cost": encode_float(self.gbest_cost)}

    def _load(self, d: dict[str, Any]) -> None:
        self._pop_load(d)
        self.vel = decode_array(d["vel"])
        self.pbest = decode_array(d["pbest"])
        self.pbest_cost = decode_array(d["pbest_cost"])
        self.gbest = None if d["gbest"] is None else decode_array(d["gbest"])
        self.gbest_cost = decode_float(d["gbest_cost"])
