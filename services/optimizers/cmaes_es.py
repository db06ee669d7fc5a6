"""CMA-ES through the `cmaes` package (Hansen's CMA-ES; not used in the paper).

A thin wrapper in the manner of Optuna's ``_cmaes.py``: the `cmaes.CMA` object
owns the math; this class tags candidates with their generation and collects
results until a generation is complete. Differences from Optuna: the state is
JSON (every attribute of the `cmaes.CMA` object, type-tagged), not a pickle.

- The search runs in the unit box (``bounds = [0, 1]^d``; `cmaes` resamples,
  then clips, candidates outside).
- Default population 30 (the paper's population for GA/PSO/GWO and the batch
  our scheduler dispatches; `cmaes`' own default would be 12 in 15-D); mean at
  the warm start if given, else the box centre. Initial step ``sigma0`` (unit
  box): 0.3 from the centre, but 0.05 around a warm start, because a warm start
  asks for refinement of a known good point: on the paper's test case 2
  (bounded box, manual warm start, 1,500 evaluations) sigma0 = 0.3 reached a
  cost of 204, 0.1 reached 214 and 0.05 reached 155 (baseline 221), since most
  of the bounded box is infeasible (random search aborts 4 flights in 5).
- A generation is told to `cmaes` as soon as ``population`` of its candidates
  are back (in arrival order); costs that are inf are replaced by a value worse
  than every finite one (CMA-ES only ranks them). Extra candidates of a generation
  (asked beyond ``population``) and late results of older generations only update
  the best point.
- The warm start is asked first, outside any generation.
- Asynchronous mode: candidates are asked one at a time as results arrive (so more than one
  population ahead), and the first ``population`` results to arrive are told together,
  whatever generation drew them: a candidate drawn from an older distribution is told as if
  it came from the current one, which `cmaes` allows (its ``tell`` takes any solutions) and
  which is the "injected solutions" case of Hansen, "Injecting external solutions into
  CMA-ES", arXiv:1110.4181 (2011). With ``population`` results per update and at most a fleet's
  worth of lag, the distribution moves as in the generational run, only on staler samples.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from hushtune.errors import FieldError
from services.optimizers._base import MAX_POPULATION, Optimizer, _check_number, finite_costs
from services.optimizers._codec import decode_array, decode_value, encode_array, encode_value

_WARM_TAG = -1


class CmaEs(Optimizer):
    """CMA-ES with generation bookkeeping and JSON state."""

    algorithm = "cmaes"
    DEFAULTS: ClassVar[dict[str, Any]] = {"population": 30, "sigma0": None, "lr_adapt": False}
    SIGMA0_COLD = 0.3
    SIGMA0_WARM = 0.05
    ALIASES: ClassVar[dict[str, str]] = {"popsize": "population"}

    @classmethod
    def check_settings(cls, s: dict[str, Any]) -> None:
        _check_number("population", s["population"], lo=2, hi=MAX_POPULATION, integer=True)
        s["population"] = int(s["population"])
        if s["sigma0"] is not None:
            _check_number("sigma0", s["sigma0"], lo=0.0, hi=1.0, lo_open=True)
        if not isinstance(s["lr_adapt"], bool):
            raise FieldError("settings.lr_adapt", f"must be a bool, got {s['lr_adapt']!r}")

    def _init(self) -> None:
        import cmaes

        mean = self._warm_u.copy() if self._warm_u is not None else np.full(self.dim, 0.5)
        bounds = np.tile(np.array([0.0, 1.0]), (self.dim, 1))
        seed = int(self.rng.integers(0, 2**31 - 1))
        sigma0 = self.settings["sigma0"]
        if sigma0 is None:
            sigma0 = self.SIGMA0_WARM if self._warm_u is not None else self.SIGMA0_COLD
        self.cma = cmaes.CMA(mean=mean, sigma=float(sigma0), bounds=bounds, seed=seed,
                             population_size=self.settings["population"], lr_adapt=self.settings["lr_adapt"])
        self._told_u: list[np.ndarray] = []
        self._told_c: list[float] = []

    def _ask(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        U = np.empty((n, self.dim))
        tags = np.zeros((n, 2), np.int64)
        start = 0
        warm = self._consume_warm()
        if warm is not None:
            U[0], tags[0, 0] = warm, _WARM_TAG
            start = 1
        for i in range(start, n):
            U[i] = self.cma.ask()
            tags[i, 0] = self.cma.generation
        return U, tags

    def _tell(self, U: np.ndarray, tags: np.ndarray, costs: np.ndarray) -> None:
        for u, (gen, _), c in zip(U, tags, costs, strict=True):
            if gen == _WARM_TAG or (gen != self.cma.generation and not self.asynchronous):
                continue
            self._told_u.append(u)
            self._told_c.append(float(c))
            if len(self._told_u) == self.cma.population_size:
                fc = finite_costs(np.array(self._told_c))
                self.cma.tell([(x, float(v)) for x, v in zip(self._told_u, fc, strict=True)])
                self._told_u, self._told_c = [], []

    def _state(self) -> dict[str, Any]:
        return {
            "cma": {k: encode_value(v) for k, v in self.cma.__dict__.items()},
            "told_u": encode_array(np.array(self._told_u).reshape(-1, self.dim)),
            "told_c": encode_array(np.array(self._told_c, dtype=np.float64)),
        }

    def _load(self, d: dict[str, Any]) -> None:
        import cmaes

        self.cma = cmaes.CMA.__new__(cmaes.CMA)
        for k, v in d["cma"].items():
            setattr(self.cma, k, decode_value(v))
        self._told_u = list(decode_array(d["told_u"]))
        self._told_c = [float(c) for c in decode_array(d["told_c"])]
