"""Shared fixtures of the simulator tests: the rotor table kind and small scenarios.

The tests fly the real rotor table of the default scenario (never a stand-in): missing
surrogate weights fail the tests instead of switching them to another rotor.
"""

from __future__ import annotations

import dataclasses

import pytest

from sim.missions import Mission
from sim.params import Scenario


def rotor_kind() -> str:
    """The rotor table the default scenario uses."""
    return Scenario.default("training_composite").rotor_model


@pytest.fixture(scope="session")
def rotor_model() -> str:
    return rotor_kind()


def hover_scenario(rotor_model: str, target: tuple[float, float, float] = (1.0, 1.0, 10.0),
                   horizon_s: float = 25.0, **sim_changes: object) -> Scenario:
    """Climb to ``target`` and stay there (end radius 0: the mission never ends early)."""
    m = Mission.from_waypoints([{"x": target[0], "y": target[1], "z": target[2]}], name="hover")
    sc = Scenario.default(m).replace(rotor_model=rotor_model)
    return sc.replace(sim=dataclasses.replace(sc.sim, end_radius_m=0.0, horizon_s=horizon_s, **sim_changes))


def mission_scenario(rotor_model: str, mission: str = "training_composite", turbulence: bool = False,
                     **sim_changes: object) -> Scenario:
    sc = Scenario.default(mission, turbulence=turbulence).replace(rotor_model=rotor_model)
    if sim_changes:
        sc = sc.replace(sim=dataclasses.replace(sc.sim, **sim_changes))
    return sc
