"""GWO's ``a`` schedules and its budget plan (paper Eq. 26: a falls linearly from 2 to 0).

The default schedule ends one step short of 0 (``services.optimizers.gwo``), so that no generation
collapses to one point; ``a_schedule: "paper"`` keeps Eq. 26 as written.
"""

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


def test_paper_schedule_falls_linearly_to_zero_at_the_planned_end() -> None:
    seen = _a_per_generation({"planned_evaluations": 300, "a_schedule": "paper"}, 420)
    T = 300 // 30 - 1   # generation 0 is the initial population
    assert seen[0] == 2.0
    assert seen[T] == pytest.approx(0.0, abs=1e-12)
    assert np.allclose([seen[t] for t in range(T + 1)], 2.0 * (1 - np.arange(T + 1) / T))
    assert all(seen[t] == 0.0 for t in seen if t > T)  # stays at 0 beyond the plan


def test_default_schedule_falls_linearly_but_never_reaches_zero() -> None:
    seen = _a_per_generation({"planned_evaluations": 300}, 420)
    T = 300 // 30 - 1
    assert seen[0] == 2.0
    assert np.allclose([seen[t] for t in range(T + 1)], 2.0 * (1 - np.arange(T + 1) / (T + 1)))
    assert seen[T] == pytest.approx(0.2)   # one step of the line short of 0
    assert all(seen[t] == seen[T] for t in seen if t > T)  # and there it stays beyond the plan


def test_plan_from_wall_time_and_measured_rate() -> None:
    settings = {"wall_time_s": 100.0, "evaluations_per_second": 3.0, "a_schedule": "paper"}
    seen = _a_per_generation(settings, 300)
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


def _generations(settings: dict, n_evals: int, dim: int = 15) -> list[np.ndarray]:
    """The candidates of each generation on a shifted sphere (unit box), as a study asks them."""
    opt = make_optimizer({"algorithm": "gwo", "settings": settings}, dim, (np.zeros(dim), np.ones(dim)), 3)
    out = []
    for _ in range(n_evals // settings.get("population", 30)):
        X = opt.ask(settings.get("population", 30))
        out.append(X)
        opt.tell(X, ((X - 0.3) ** 2).sum(1))
    return out


@pytest.mark.parametrize("planned", [300, 120])
def test_no_generation_is_one_point_with_the_default_schedule(planned: int) -> None:
    # 300 evaluations of 30 wolves, and 150 % of the plan (generations beyond it).
    gens = _generations({"planned_evaluations": planned}, 450)
    assert len(gens) == 15
    for t, X in enumerate(gens):
        assert len(np.unique(X, axis=0)) == len(X), f"generation {t} repeats a point"


def test_paper_schedule_collapses_its_last_planned_generation() -> None:
    # What the default avoids: with a = 0 (Eq. 24: A = 0) Eq. 25 puts every wolf on the leaders' mean.
    gens = _generations({"planned_evaluations": 300, "a_schedule": "paper"}, 300)
    assert [len(np.unique(X, axis=0)) for X in gens[:-1]] == [30] * 9
    assert len(np.unique(gens[-1], axis=0)) == 1


def test_a_schedule_is_checked_and_a_state_without_it_restores_as_paper() -> None:
    from services.optimizers import restore

    box = (np.zeros(3), np.ones(3))
    with pytest.raises(ValueError, match=r"settings\.a_schedule"):
        make_optimizer({"algorithm": "gwo", "settings": {"a_schedule": "zero"}}, 3, box, 0)
    paper = {"planned_evaluations": 300, "a_schedule": "paper"}
    opt = make_optimizer({"algorithm": "gwo", "settings": paper}, 3, box, 0)
    state = opt.state()
    del state["settings"]["a_schedule"], state["algo"]["a_schedule"]   # as saved before the setting
    again = restore({"algorithm": "gwo", "settings": {"planned_evaluations": 300}}, state)
    assert again.settings["a_schedule"] == "paper"
    for _ in range(10):
        X, Y = opt.ask(30), again.ask(30)
        assert np.array_equal(X, Y)
        opt.tell(X, (X ** 2).sum(1))
        again.tell(Y, (Y ** 2).sum(1))
