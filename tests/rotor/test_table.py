"""RotorTable: shape and grids of the contract, agreement with its source model, validation."""

from __future__ import annotations

import numpy as np
import pytest

from sim.rotor import RotorTable, TableRotor, build_rotor_table, default_rotor_table


def test_default_table_follows_the_contract() -> None:
    tab = default_rotor_table()
    assert tab is default_rotor_table()  # cached per process
    assert tab.thrust.shape == tab.torque.shape == (401, 81)
    assert tab.thrust.dtype == np.float64
    assert tab.rpm[0] == 0 and tab.rpm[-1] == 4000 and tab.v_inf[-1] == 20
    assert tab.source == "surrogate"


def test_table_agrees_with_its_source_model(surrogate, table_rotor) -> None:
    tab = table_rotor.table
    rr, vv = np.meshgrid(tab.rpm[::7], tab.v_inf[::5], indexing="ij")
    t_src, q_src, _ = surrogate.forces(rr, vv)
    t_tab, q_tab, _ = table_rotor.forces(rr, vv)
    np.testing.assert_allclose(t_tab, t_src, rtol=1e-12, atol=1e-12)  # nodes are exact
    np.testing.assert_allclose(q_tab, q_src, rtol=1e-12, atol=1e-12)
    rng = np.random.default_rng(3)
    r, v = rng.uniform(1000, 3000, 300), rng.uniform(0, 5, 300)  # between nodes, flight envelope
    t_src, q_src, _ = surrogate.forces(r, v)
    t_tab, q_tab, _ = table_rotor.forces(r, v)
    # bilinear error of the 10 RPM x 0.25 m/s grid, largest across the MLP's activation kinks
    assert np.max(np.abs(t_tab / t_src - 1)) < 5e-3
    assert np.max(np.abs(q_tab / q_src - 1)) < 5e-3
    assert np.mean(np.abs(q_tab / q_src - 1)) < 5e-4


def test_bemt_table_agrees_with_bemt(bemt) -> None:
    tab = build_rotor_table(bemt, rpm_step=100.0, v_step=2.0)
    assert tab.source == "bemt"
    t, q, _ = bemt.forces(tab.rpm[:, None], tab.v_inf[None, :])
    np.testing.assert_array_equal(tab.thrust, t)
    np.testing.assert_array_equal(tab.torque, q)


def test_table_rotor_range_checks(table_rotor) -> None:
    with pytest.raises(ValueError, match="v_inf"):
        table_rotor.forces(1000.0, 25.0)


def test_bad_table_and_steps_raise() -> None:
    with pytest.raises(ValueError, match="rpm"):
        RotorTable(np.array([0.0, 1.0, 3.0]), np.array([0.0, 1.0]), np.zeros((3, 2)), np.zeros((3, 2)))
    with pytest.raises(ValueError, match="thrust"):
        RotorTable(np.array([0.0, 1.0]), np.array([0.0, 1.0]), np.full((2, 2), np.nan), np.zeros((2, 2)))
    with pytest.raises(ValueError, match="rpm_step"):
        build_rotor_table(TableRotor(default_rotor_table()), rpm_step=7.0)
    with pytest.raises(ValueError, match="kind"):
        default_rotor_table("cfd")
