"""Physics every RotorModel must obey (BEMT, surrogate, table alike)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.rotor import RotorModel, load_rotor_model
from sim.rotor.report import hover_rpm, ideal_hover_power


def test_is_a_rotor_model(model) -> None:
    assert isinstance(model, RotorModel)


@pytest.mark.parametrize("v", [0.0, 0.5, 5.0, 20.0])
def test_zero_at_zero_rpm(model, v: float) -> None:
    t, q, p = model.forces(0.0, v)
    assert (float(t), float(q), float(p)) == (0.0, 0.0, 0.0)


def test_finite_and_non_negative_on_the_whole_range(model, grid) -> None:
    t, q, p = model.forces(*grid)
    for arr in (t, q, p):
        assert arr.shape == grid[0].shape
        assert np.all(np.isfinite(arr))
        assert np.all(arr >= 0.0)
    # the propulsive state is reached somewhere on every V_inf line
    assert np.all(t[-1, :] > 0)


def test_thrust_and_power_grow_with_rpm(model, grid) -> None:
    t, _, p = model.forces(*grid)
    assert np.all(np.diff(t, axis=0) >= 0.0)
    assert np.all(np.diff(p, axis=0) >= 0.0)
    # strictly where the rotor produces thrust
    on = t[:-1] > 0
    assert np.all(np.diff(t, axis=0)[on] > 0.0)
    assert np.all(np.diff(p, axis=0)[on] > 0.0)


def test_thrust_falls_with_climb_inflow(model, grid) -> None:
    t, _, _ = model.forces(*grid)
    assert np.all(np.diff(t, axis=1) <= 0.0)
    on = t[:, :-1] > 0
    assert np.all(np.diff(t, axis=1)[on] < 0.0)


def test_power_is_torque_times_omega(model, grid) -> None:
    _, q, p = model.forces(*grid)
    np.testing.assert_allclose(p, q * grid[0] * (2 * math.pi / 60), rtol=1e-14, atol=0)


def test_static_thrust_coefficient_nearly_constant(model) -> None:
    rpm = np.linspace(1000, 3000, 21)
    t, _, _ = model.forces(rpm, 0.0)
    ct = t / (1.225 * (rpm / 60) ** 2 * 0.6**4)
    assert ct.max() / ct.min() - 1 < 0.01
    assert 0.05 < ct.mean() < 0.2  # a plausible static C_T for a 2-blade 0.6 m propeller


def test_hover_power_at_least_ideal_induced_power(model) -> None:
    rpm = np.array([1000.0, 1700.0, 2500.0, 3000.0])
    t, _, p = model.forces(rpm, 0.0)
    ideal = ideal_hover_power(t, 1.225, math.pi * 0.3**2)
    assert np.all(p >= ideal)
    fm = ideal / p
    assert np.all((fm > 0.4) & (fm < 0.9))  # real rotors: figure of merit ~0.5-0.8


def test_hover_rpm_leaves_control_authority(model) -> None:
    h = hover_rpm(model)
    assert 1500 < h < 2000  # physics.md: a prototype of this model hovered at ~1689 RPM
    assert h < 0.7 * 3000


def test_broadcasting(model) -> None:
    t, q, p = model.forces(np.array([1000.0, 2000.0, 3000.0]), 2.0)
    assert t.shape == q.shape == p.shape == (3,)
    t2, _, _ = model.forces(np.full((2, 3), 2000.0), np.zeros((2, 1)))
    assert t2.shape == (2, 3)


@pytest.mark.parametrize(
    ("rpm", "v", "word"),
    [(-1.0, 0.0, "rpm"), (math.nan, 0.0, "rpm"), (math.inf, 0.0, "rpm"), (1000.0, math.nan, "v_inf"),
     (1000.0, -0.5, "v_inf")],
)
def test_bad_inputs_raise_value_error_naming_the_argument(model, rpm, v, word) -> None:
    with pytest.raises(ValueError, match=word):
        model.forces(np.array([1000.0, rpm]), np.array([0.0, v]))


def test_load_rotor_model_kinds() -> None:
    for kind in ("bemt", "surrogate", "table"):
        assert load_rotor_model(kind).kind == kind
    with pytest.raises(ValueError, match="kind"):
        load_rotor_model("cfd")
