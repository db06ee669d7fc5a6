"""Grey wolf optimizer (paper Eq. 23-26; Mirjalili et al. 2014).

Default: 30 wolves (Table E.8). The leaders alpha, beta, delta are the three
best points evaluated so far (as in the original code, which keeps the leader
scores across iterations). Over the planned iterations
``T = planned_evaluations / population - 1`` (generation 0 is the initial
population, generation ``t`` is built by update ``t``), ``a`` falls linearly
from 2, as Eq. 26 says; ``settings.a_schedule`` chooses where it ends:

- ``"positive"`` (default since issue 17): ``a = 2 (1 - t / (T + 1))``, ending at
  ``2 / (T + 1)`` on the last planned generation and staying there beyond the plan.
- ``"paper"``: ``a = 2 (1 - t / T)``, ending at 0 on the last planned generation and
  staying 0 beyond it (the sequences of studies made before issue 17, bit for bit).

Why not the paper's end point: with ``a = 0`` Eq. 24 gives ``A = 0``, so Eq. 25 puts
every wolf at ``(X_alpha + X_beta + X_delta) / 3``: the whole last generation (10 %
of a 300-evaluation study of 30 wolves) is one point evaluated 30 times, and every
generation past the plan again. Ending one step short keeps the last step's
exploitation (``|A| <= 2 / (T + 1)``, a tenth of the first step's 2 for T = 9)
while each wolf still moves on its own draw of Eq. 24-25 (Eq. 23 unchanged).
``hushtune reproduce`` and the paper-case campaigns keep ``"paper"``, so the
paper's tables follow Eq. 26 as written; the study's evaluation cache
(``services.studies.cache``) then simulates its collapsed generation once.
A state saved before the setting existed restores as ``"paper"``.

The plan, in order of precedence:

1. ``settings.planned_evaluations`` (an evaluation budget);
2. ``settings.wall_time_s * settings.evaluations_per_second``: a wall-time budget
   and the evaluation rate the caller measured (the optimizer itself never reads
   a clock, so it stays deterministic);
3. 6,000 evaluations (the paper's test case 1 budget).

A scheduler whose measured rate changes may call `GreyWolf.replan`; the new
plan is part of the state, so a restore continues identically.

Asynchronous mode: the leaders are updated as each result arrives, and the wolf whose result
arrived first moves next (Eq. 23-25 on its own row with the current leaders), the asynchronous
scheme of Koh et al. 2006 (``services.optimizers._population``) applied to GWO's leader update;
``a`` follows the told evaluations, ``t = told // population``, so it falls on the same plan.
No published asynchronous GWO is followed to the letter.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np

from hushtune.errors import FieldError
from services.optimizers._base import MAX_PLANNED_EVALUATIONS, _check_number
from services.optimizers._codec import decode_array, encode_array, encode_float
from services.optimizers._population import PopulationOptimizer
from services.optimizers._swarm import A_SCHEDULES, gwo_a, gwo_step

DEFAULT_PLANNED_EVALUATIONS = 6000
MAX_WALL_TIME_S = 30 * 86_400.0
"""Longest ``wall_time_s`` (the study budget's ``MAX_ACTIVE_SECONDS``)."""
MAX_RATE = 1e4
"""Largest ``evaluations_per_second`` (their product stays within ``MAX_PLANNED_EVALUATIONS`` x 300)."""


class GreyWolf(PopulationOptimizer):
    """GWO with the leader hierarchy updated as results arrive."""

    algorithm = "gwo"
    DEFAULTS: ClassVar[dict[str, Any]] = {
        "population": 30, "wall_time_s": None, "evaluations_per_second": None, "a_schedule": "positive"}

    @classmethod
    def check_settings(cls, s: dict[str, Any]) -> None:
        super().check_settings(s)
        if s["a_schedule"] not in A_SCHEDULES:
            raise FieldError("settings.a_schedule",
                             f"must be one of {list(A_SCHEDULES)}, got {s['a_schedule']!r}")
        if (s["wall_time_s"] is None) != (s["evaluations_per_second"] is None):
            raise FieldError("settings.wall_time_s", "goes together with settings.evaluations_per_second")
        if s["wall_time_s"] is not None:
            _check_number("wall_time_s", s["wall_time_s"], lo=0.0, hi=MAX_WALL_TIME_S, lo_open=True)
            _check_number("evaluations_per_second", s["evaluations_per_second"], lo=0.0, hi=MAX_RATE,
                          lo_open=True)

    def _planned_from_settings(self) -> int:
        s = self.settings
        if s["planned_evaluations"] is not None:
            return int(s["planned_evaluations"])
        if s["wall_time_s"] is not None:
            return max(1, int(s["wall_time_s"] * s["evaluations_per_second"]))
        return DEFAULT_PLANNED_EVALUATIONS

    def _init_population(self) -> None:
        self.plan = self._planned_from_settings()
        self.leaders = np.zeros((3, self.dim))
        self.leader_cost = np.full(3, math.inf)

    def replan(self, planned_evaluations: int) -> None:
        """Change the evaluation plan (e.g. after measuring the evaluation rate)."""
        _check_number("planned_evaluations", planned_evaluations, lo=1, hi=MAX_PLANNED_EVALUATIONS,
                      integer=True)
        self.plan = int(planned_evaluations)

    @property
    def planned_iterations(self) -> int:
        return max(1, math.ceil(self.plan / self.settings["population"]) - 1)

    @property
    def a(self) -> float:
        """``a`` of the current generation."""
        return gwo_a(self.generation, self.planned_iterations, self.settings["a_schedule"])

    def _advance(self) -> None:
        known = int(np.isfinite(self.leader_cost).sum())
        self.generation += 1
        if known == 0:
            # Nothing evaluated yet (or everything failed): explore uniformly.
            self.pop = self.rng.random(self.pop.shape)
        else:
            leaders = self.leaders.copy()
            leaders[known:] = leaders[0]  # fewer than three leaders: alpha stands in
            self.pop = gwo_step(self.pop, leaders, self.a, self.rng)
        self._queue = list(range(self.pop.shape[0]))

    def _move(self, slot: int) -> np.ndarray:
        self.generation = self.n_told // self.settings["population"]
        known = int(np.isfinite(self.leader_cost).sum())
        if known == 0:
            return self.rng.random(self.dim)
        leaders = self.leaders.copy()
        leaders[known:] = leaders[0]
        return gwo_step(self.pop[slot:slot + 1], leaders, self.a, self.rng)[0]

    def _tell(self, U: np.ndarray, tags: np.ndarray, costs: np.ndarray) -> None:
        if self.asynchronous:
            self._told_async(tags)
        for u, c in zip(U, costs, strict=True):
            if not c < self.leader_cost[2]:
                continue
            k = int(np.searchsorted(self.leader_cost, c, side="right"))
            self.leaders[k + 1:] = self.leaders[k:2].copy()
            self.leader_cost[k + 1:] = self.leader_cost[k:2].copy()
            self.leaders[k] = u
            self.leader_cost[k] = c

    def _state(self) -> dict[str, Any]:
        return {**self._pop_state(), "plan": self.plan, "leaders": encode_array(self.leaders),
                "leader_cost": [encode_float(c) for c in self.leader_cost],
                "a_schedule": self.settings["a_schedule"]}

    def _load(self, d: dict[str, Any]) -> None:
        self._pop_load(d)
        self.plan = int(d["plan"])
        self.leaders = decode_array(d["leaders"])
        self.leader_cost = np.array([float(c) for c in d["leader_cost"]])
        # A state from before the setting existed was made with the paper's schedule.
        self.settings["a_schedule"] = d.get("a_schedule", "paper")
