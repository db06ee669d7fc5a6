"""Random search: uniform sampling of the box, the floor every other method must beat.

It is also the reference implementation of the `Optimizer` hooks.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from services.optimizers._base import Optimizer


class RandomSearch(Optimizer):
    """Uniform i.i.d. candidates in the unit box; the warm start (if any) comes first."""

    algorithm = "random"
    DEFAULTS: ClassVar[dict[str, Any]] = {}

    def _init(self) -> None:
        pass

    def _ask(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        U = self.rng.random((n, self.dim))
        warm = self._consume_warm()
        if warm is not None:
            U[0] = warm
        return U, np.zeros((n, 2), np.int64)

    def _tell(self, U: np.ndarray, tags: np.ndarray, costs: np.ndarray) -> None:
        pass  # nothing to learn; the base keeps the best point

    def _state(self) -> dict[str, Any]:
        return {}

    def _load(self, d: dict[str, Any]) -> None:
        pass
