"""One contract suite run against every optimizer (box, order, JSON state, restore identity).

Restore identity uses 300 evaluations per algorithm in a 6-D box with mixed linear and
log coordinates; BO, SAC and TD3 run with smaller models (``helpers.FAST``: fewer
acquisition candidates and training points, narrower networks), which changes their
cost, not the logic whose determinism is being checked.
"""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from services.optimizers import ALGORITHMS, make_optimizer, restore
from tests.optimizers.helpers import DIM, LOWER, UPPER, bounds, make_ops, objective, run, spec


@pytest.mark.parametrize("algo", ALGORITHMS)
def test_restore_identity_bit_for_bit(algo: str) -> None:
    """300 evaluations: uninterrupted vs. restored through JSON at random points."""
    ops = make_ops(300, seed=3)
    rng = np.random.default_rng(11)
    ask_idx = [k for k, (op, _) in enumerate(ops) if op == "ask"]
    # between an ask and its tell (mid-ask), plus random other points
    points = set(rng.choice(ask_idx, 4, replace=False).tolist()) | set(
        rng.choice(len(ops), 4, replace=False).tolist())
    a = run(algo, ops)
    b = run(algo, ops, restore_after=points)
    assert len(a) == len(b)
    for xa, xb in zip(a, b, strict=True):
        assert xa.tobytes() == xb.tobytes()


@pytest.mark.parametrize("algo", ALGORITHMS)
def test_candidates_inside_box_and_state_is_json(algo: str) -> None:
    ops = make_ops(120, seed=5)
    opt = make_optimizer(spec(algo), DIM, bounds(), 1)
    rows: list[np.ndarray] = []
    for op, arg in ops:
        if op == "ask":
            X = opt.ask(arg)
            assert X.shape == (arg, DIM)
            assert np.all(X >= LOWER) and np.all(X <= UPPER)
            rows += list(X)
        else:
            X = np.array([rows[i] for i in arg])
            opt.tell(X, objective(X))
        state = opt.state()
        text = json.dumps(state, allow_nan=False)
        again = restore(spec(algo), json.loads(text)).state()
        assert json.dumps(again, sort_keys=True) == json.dumps(json.loads(text), sort_keys=True)
    assert opt.n_told == 120 and opt.n_pending == 0
    assert np.isfinite(opt.best_cost)


@pytest.mark.parametrize("algo", ALGORITHMS)
def test_warm_start_is_first_candidate(algo: str) -> None:
    w = (LOWER + UPPER) / 3.0 + 0.1
    opt = make_optimizer(spec(algo), DIM, bounds(), 2, warm_start=w)
    X = opt.ask(4)
    assert X[0].tobytes() == w.tobytes()
    opt.tell(X, objective(X))
    if algo != "ga":  # a GA child copied from the warm-start parent without mutation may repeat it
        assert not any(np.array_equal(x, w) for x in opt.ask(30))  # handed out once


@pytest.mark.parametrize("algo", ALGORITHMS)
def test_warm_start_outside_box_is_clipped_with_warning(algo: str) -> None:
    w = UPPER + 1.0
    w[0] = LOWER[0] - 3.0
    with pytest.warns(UserWarning, match="warm_start outside the bounds"):
        opt = make_optimizer(spec(algo), DIM, bounds(), 2, warm_start=w)
    X = opt.ask(1)
    assert np.array_equal(X[0], np.clip(w, LOWER, UPPER))


@pytest.mark.parametrize("algo", ALGORITHMS)
def test_all_failed_costs_do_not_break(algo: str) -> None:
    opt = make_optimizer(spec(algo), DIM, bounds(), 4)
    for _ in range(3):
        X = opt.ask(30)
        opt.tell(X, np.full(30, np.inf))
    X = opt.ask(30)
    assert np.all(np.isfinite(X)) and np.all(X >= LOWER) and np.all(X <= UPPER)
    opt.tell(X, np.where(np.arange(30) % 2 == 0, np.nan, 1e6))
    assert opt.best_cost == 1e6


@pytest.mark.parametrize("algo", ALGORITHMS)
def test_tell_rejects_rows_not_asked(algo: str) -> None:
    opt = make_optimizer(spec(algo), DIM, bounds(), 0)
    X = opt.ask(3)
    with pytest.raises(ValueError, match="not asked"):
        opt.tell(X[:1] * 0.5 + LOWER * 0.5 + 1e-3, [1.0])
    opt.tell(X[::-1], [3.0, 2.0, 1.0])
    with pytest.raises(ValueError, match="already told"):
        opt.tell(X[:1], [1.0])
    with pytest.raises(ValueError, match="costs"):
        opt.tell(opt.ask(2), [1.0])


@pytest.mark.parametrize("algo", ALGORITHMS)
@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"spec": {"algorithm": "annealing"}}, "spec.algorithm"),
        ({"bounds": {"lower": [0, 0, 1, 0, 0, 0], "upper": [1, 1, 1, 1, 1, 1]}}, "bounds.lower"),
        ({"bounds": {"lower": [0, 0, 2, 0, 0, 0], "upper": [1, 1, 1, 1, 1, 1]}}, "bounds.lower"),
        ({"bounds": {"lower": [0, np.nan, 0, 0, 0, 0], "upper": [1] * 6}}, "bounds.lower"),
        ({"bounds": {"lower": [0] * 6, "upper": [1, 1, np.nan, 1, 1, 1]}}, "bounds.upper"),
        ({"settings": {"population": 1}}, "settings.population"),
        ({"settings": {"no_such_setting": 3}}, "settings.no_such_setting"),
        ({"settings": {"planned_evaluations": 0}}, "settings.planned_evaluations"),
    ],
)
def test_bad_specs_name_the_field(algo: str, kwargs: dict, field: str) -> None:
    sp = kwargs.get("spec", {"algorithm": algo, "settings": kwargs.get("settings", {})})
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        make_optimizer(sp, DIM, kwargs.get("bounds", bounds()), 0)


def test_restore_rejects_a_different_algorithm() -> None:
    state = make_optimizer(spec("ga"), DIM, bounds(), 0).state()
    with pytest.raises(ValueError, match=r"spec\.algorithm"):
        restore(spec("pso"), state)
    with pytest.raises(ValueError, match=r"settings\.population"):
        restore({"algorithm": "ga", "settings": {"population": 40}}, state)


@pytest.mark.parametrize("algo", ALGORITHMS)
def test_same_seed_same_run_other_seed_other_run(algo: str) -> None:
    ops = make_ops(60, seed=1)
    a, b = run(algo, ops, seed=5), run(algo, ops, seed=5)
    c = run(algo, ops, seed=6)
    assert all(x.tobytes() == y.tobytes() for x, y in zip(a, b, strict=True))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=True))


def test_import_is_torch_free_and_does_not_warn() -> None:
    import subprocess
    import sys

    code = ("import sys, warnings; warnings.simplefilter('error'); import services.optimizers as o; "
            "o.make_optimizer({'algorithm': 'gwo'}, 15, 'bounded', 0).ask(30); "
            "assert 'torch' not in sys.modules and 'optuna' not in sys.modules, sorted(sys.modules)")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_restore_in_another_process_continues_identically() -> None:
    """State written here, restored in a fresh interpreter: the next candidates agree."""
    import subprocess
    import sys

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for algo in ("cmaes", "sac"):
            opt = make_optimizer(spec(algo), DIM, bounds(), 9)
            for _ in range(3):
                X = opt.ask(30)
                opt.tell(X, objective(X))
            blob = json.dumps(opt.state())
            expected = opt.ask(30)
            code = ("import json, sys; from services.optimizers import restore; "
                    "o = restore(json.loads(sys.argv[1]), json.loads(sys.stdin.read())); "
                    "sys.stdout.write(o.ask(30).tobytes().hex())")
            out = subprocess.run([sys.executable, "-c", code, json.dumps(spec(algo))], input=blob,
                                 capture_output=True, text=True, check=True).stdout
            assert bytes.fromhex(out) == expected.tobytes()
