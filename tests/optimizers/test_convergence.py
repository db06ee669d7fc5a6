"""Each method improves a convex quadratic by orders of magnitude within 1,000 evaluations."""

from __future__ import annotations

import numpy as np
import pytest

from services.optimizers import ALGORITHMS, make_optimizer
from tests.optimizers.helpers import FAST

D = 5
W = np.linspace(1.0, 10.0, D)          # condition number 10
OPT = np.array([2.1, -3.3, 0.7, 4.2, -1.4])  # away from the centre of [-5, 5]^5


def _ratio(algo: str, seed: int = 0) -> float:
    """best cost after 1,020 evaluations / median cost of the first batch of 30."""
    settings = {**FAST.get(algo, {}), "planned_evaluations": 1020}
    box = (np.full(D, -5.0), np.full(D, 5.0))
    opt = make_optimizer({"algorithm": algo, "settings": settings}, D, box, seed)
    first = None
    for _ in range(34):
        X = opt.ask(30)
        c = (W * (X - OPT) ** 2).sum(1)
        opt.tell(X, c)
        first = np.median(c) if first is None else first
    return opt.best_cost / first


@pytest.mark.slow
@pytest.mark.parametrize("algo", [a for a in ALGORITHMS if a != "random"])
def test_improves_quadratic_by_orders_of_magnitude(algo: str) -> None:
    ratio = _ratio(algo)
    assert ratio < 1e-2, f"{algo}: best/initial = {ratio:.3g}"
    assert ratio < 0.2 * _ratio("random"), f"{algo} not clearly better than random search"
