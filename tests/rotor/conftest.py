"""Shared rotor models (built once per test session; the BEMT compiles on first use)."""

from __future__ import annotations

import numpy as np
import pytest

from sim.rotor import BemtRotor, SurrogateRotor, TableRotor, build_rotor_table


@pytest.fixture(scope="session")
def bemt() -> BemtRotor:
    return BemtRotor()


@pytest.fixture(scope="session")
def surrogate() -> SurrogateRotor:
    return SurrogateRotor()


@pytest.fixture(scope="session")
def table_rotor(surrogate: SurrogateRotor) -> TableRotor:
    return TableRotor(build_rotor_table(surrogate))


@pytest.fixture(scope="session", params=["bemt", "surrogate", "table"])
def model(request: pytest.FixtureRequest, bemt, surrogate, table_rotor):
    """Every RotorModel implementation: one contract suite for all of them."""
    return {"bemt": bemt, "surrogate": surrogate, "table": table_rotor}[request.param]


@pytest.fixture(scope="session")
def grid() -> tuple[np.ndarray, np.ndarray]:
    """0-4000 RPM x 0-20 m/s, 41 x 41 points, as (rpm[n_rpm, n_v], v[n_rpm, n_v])."""
    return np.meshgrid(np.linspace(0, 4000, 41), np.linspace(0, 20, 41), indexing="ij")
