"""GWO's ``a`` schedule and its budget plan (paper Eq. 26: a falls linearly from 2 to 0)."""

from __future__ import annotations

import numpy as np
import pytest

from services.optimizers import make_optimizer


def _a_per_generation(settings: dict, n_evals: int) -> dict[int, float]:
    opt = make_optimizer({"algorithm": "gwo", "settings": settings}, 3, (np.zeros(3), np.ones(3)), 0)
    seen: dict[int, float] = {}
    for _ in range(n_evals // 30):
        X = opt.ask(30)
        seen[opt.generation] = opt.a
        opt.tell(X, (X ** 2).sum(1))
    return seen


def test_a_falls_linearly_to_zero_at_the_planned_end() -> None:
    seen = _a_per_generation({"planned_evaluations": 300}, 420)
    T = 300 // 30 - 1   # generation 0 is the initial population
    assert seen[0] == 2.0
    assert seen[T] == pytest.approx(0.0, abs=1e-12)
    assert np.allclose([seen[t] for t in range(T + 1)], 2.0 * (1 - np.arange(T + 1) / T))
    assert all(seen[t] == 0.0 for t in seen if t > T)  # stays at 0 beyond the plan


def test_plan_from_wall_time_and_measured_rate() -> None:
    seen = _a_per_generation({"wall_time_s": 100.0, "evaluations_per_second": 3.0}, 300)
    assert seen[9] == pytest.approx(0.0, abs=1e-12)   # 300 planned evaluations
    with pytest.raises(ValueError, match=r"settings\.wall_time_s"):
        make_optimizer({"algorithm": "gwo", "settings": {"wall_time_s": 10.0}}, 3, (np.zeros(3), np.ones(3)),
                       0)


def test_replan_is_part_of_the_state() -> None:
    from services.optimizers import restore

    opt = make_optimizer({"algorithm": "gwo", "settings": {"planned_evaluations": 3000}}, 3,
                         (np.zeros(3), np.ones(3)), 0)
    opt.replan(600)
    again = restore({"algorithm": "gwo", "settings": {"planned_evaluations": 3000}}, opt.state())
    assert again.planned_iterations == 600 // 30 - 1


def test_leaders_are_the_three_best_so_far() -> None:
    opt = make_optimizer({"algorithm": "gwo", "settings": {"population": 5}}, 2, (np.zeros(2), np.ones(2)), 0)
    X = opt.ask(5)
    c = np.array([5.0, 1.0, np.inf, 3.0, 2.0])
    opt.tell(X[::-1], c[::-1])
    assert opt.leader_cost.tolist() == [1.0, 2.0, 3.0]
    assert np.allclose(opt.box.from_unit(opt.leaders), X[[1, 4, 3]])
