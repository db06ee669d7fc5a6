"""The evaluation cache of a study: an evaluation that was already simulated is not simulated again.

When is a trial's result a function of its gains alone? ``sim.engine.evaluate`` is
deterministic given gains, scenario and seed, and a candidate's result does not depend on its
batch-mates (``tests/sim/test_engine.py``). The seed only draws the Dryden gusts, so it matters
only when turbulence is on with ``seed_mode="per_evaluation"``. With the study's trial seeds
(``services.studies.scheduler.trial_seed``) a scenario is *deterministic* when:

- turbulence is off (any seeding: the seed is ignored), or
- turbulence uses one fixed seed (``seed_mode="fixed"``: the seed is ignored), or
- turbulence draws from the trial seed and the study seeds ``common`` (every trial gets the
  study seed, so the same gains fly the same gusts).

Only ``per_trial`` seeding through turbulence is not: every trial flies its own gusts, and its
study has no cache at all.

Scenario sets (``services.studies.scenario_sets``): a candidate's result is the aggregate over
every scenario of the set, so it is a function of the gains alone exactly when every scenario
is. With common random numbers (the default) each scenario flies its listed seeds whatever the
trial, so the set is deterministic and the cache keys on ``(gains, set key, None)``. Without
them each trial draws its own gusts from its trial seed: the set is deterministic only when no
entry has turbulence (each seed then ignored), otherwise the study has no cache.

The key is ``(gains as float64 bytes, scenario key, effective seed)``, the effective seed being
None when the seed is ignored. Bytes, not a tolerance: only a candidate identical to the last bit
is the same evaluation (the optimizers' candidates round-trip exactly through the JSON of
``trials.gains``). The cache maps a key to the trial that was simulated for it; it lives in the
scheduler's memory and is rebuilt from the stored trials whenever a scheduler takes the study up,
so a resumed study hits exactly where an uninterrupted one would.

Budget: a cache hit is a trial like any other (it counts toward ``max_evaluations`` and is told
to the optimizer with its copied cost), so every trial sequence is the same as without the cache;
only the simulation is saved. ``studies.n_cached`` counts the hits.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hushtune.names import Seeding

CacheKey = tuple[bytes, str, int | None]


def seed_matters(scenario: dict[str, Any]) -> bool:
    """Whether the trial seed changes an evaluation of ``scenario`` (a ``Scenario.to_dict()``)."""
    turbulence = scenario.get("turbulence") or {}
    return bool(turbulence.get("enabled")) and turbulence.get("seed_mode", "per_evaluation") != "fixed"


def deterministic(scenario: dict[str, Any], seeding: str) -> bool:
    """Whether the study's results are a function of the gains alone (the module docstring)."""
    return not seed_matters(scenario) or seeding == Seeding.COMMON


@dataclass(frozen=True)
class Plan:
    """What the cache makes of a batch of candidates.

    Attributes:
        hits: index -> id of the stored trial whose result the candidate takes.
        follows: index -> index of the earlier candidate of the batch it duplicates (it waits
            for that one's result).
    """

    hits: dict[int, int] = field(default_factory=dict)
    follows: dict[int, int] = field(default_factory=dict)


class EvaluationCache:
    """Key -> id of the trial simulated for it, for one study.

    Args:
        scenario_key: the study's ``scenario_key``.
        seed_matters: whether the effective seed is the trial seed (else it is ignored).
    """

    def __init__(self, scenario_key: str, *, seed_matters: bool) -> None:
        self.scenario_key = scenario_key
        self.seed_matters = seed_matters
        self._trials: dict[CacheKey, int] = {}

    def __len__(self) -> int:
        return len(self._trials)

    def key(self, gains: Sequence[float], seed: int) -> CacheKey:
        """The key of one evaluation: exact gain bytes, the scenario, the seed if it matters."""
        raw = np.asarray(gains, dtype=np.float64).tobytes()
        return (raw, self.scenario_key, int(seed) if self.seed_matters else None)

    def get(self, gains: Sequence[float], seed: int) -> int | None:
        """The id of the trial that was simulated for these gains and seed, or None."""
        return self._trials.get(self.key(gains, seed))

    def add(self, gains: Sequence[float], seed: int, trial_id: int) -> None:
        """Remember a simulated trial (the first one of a key stays)."""
        self._trials.setdefault(self.key(gains, seed), int(trial_id))

    def fill(self, trials: Iterable[tuple[int, Sequence[float], int]]) -> None:
        """Remember stored simulated trials ``(id, gains, seed)``, in number order."""
        for trial_id, gains, seed in trials:
            self.add(gains, seed, trial_id)

    def plan(self, candidates: Sequence[tuple[Sequence[float], int]]) -> Plan:
        """Which of ``candidates`` ``(gains, seed)`` are hits, and which repeat an earlier one.

        A candidate found in the cache is a hit; otherwise the first of a key in the batch is
        simulated and the later ones follow it.
        """
        out = Plan()
        first: dict[CacheKey, int] = {}
        for i, (gains, seed) in enumerate(candidates):
            k = self.key(gains, seed)
            if k in self._trials:
                out.hits[i] = self._trials[k]
            elif k in first:
                out.follows[i] = first[k]
            else:
                first[k] = i
        return out
