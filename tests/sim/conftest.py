"""Shared fixtures of the simulator tests: the rotor table kind and small scenarios.

The tests fly the real rotor table (never a stand-in): the default surrogate when
its weights are present, else the BEMT table it is trained on.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from sim.missions import Mission
from sim.params import Scenario

SURROGATE_WEIGHTS = Path(__file__).resolve().parents[2] / "sim" / "assets" / "rotor_surrogate.npz"


def rotor_kind() -> str:
    """The rotor table the default scenario uses, or BEMT while the surrogate is not trained."""
    return "surrogate" if SURROGATE_WEIGHTS.exists() else "bemt"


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
