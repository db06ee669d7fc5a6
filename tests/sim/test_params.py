"""Scenario values and missions (sim.params, sim.missions): JSON round trip, hashing, validation."""

from __future__ import annotations

import dataclasses
import json

import pytest

from sim.gains import GAIN_NAMES, bounded_box, named_gains, wide_box
from sim.missions import Mission, load_mission
from sim.params import Scenario, TurbulenceSettings


def test_scenario_round_trips_through_json_and_hashes_stably() -> None:
    sc = Scenario.default("unseen_test", turbulence=True)
    back = Scenario.from_dict(json.loads(json.dumps(sc.to_dict())))
    assert back == sc and back.key() == sc.key() and hash(back) == hash(sc)
    other = sc.replace(sim=dataclasses.replace(sc.sim, substeps=8))
    assert other.key() != sc.key()
    assert Scenario.default("training_composite").key() != Scenario.default("unseen_test").key()


def test_scenario_from_dict_rejects_unknown_fields() -> None:
    d = Scenario.default().to_dict()
    d["vehicle"]["mass"] = 3.0
    with pytest.raises(ValueError, match="vehicle"):
        Scenario.from_dict(d)
    with pytest.raises(ValueError, match="seed_mode"):
        TurbulenceSettings(seed_mode="random")


def test_reference_missions_load() -> None:
    tc = load_mission("training_composite")
    ut = load_mission("unseen_test")
    assert len(tc.waypoints) == 9 and len(ut.waypoints) == 8
    assert tc.waypoints[0][:3] == (10.0, 10.0, 70.0) and tc.start == (0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="mission"):
        load_mission("nope")


@pytest.mark.parametrize(("waypoints", "field"), [
    ([], "waypoints"),
    ([{"x": 0, "y": 0, "z": 1}] * 1001, "waypoints"),
    ([{"x": float("nan"), "y": 0, "z": 1}], r"waypoints\[0\].x"),
    ([{"x": 0, "y": 2e4, "z": 1}], r"waypoints\[0\].y"),
    ([{"x": 0, "y": 0, "z": 1}, {"x": 0, "y": 0, "z": -1}], r"waypoints\[1\].z"),
    ([{"x": 0, "y": 0, "z": 1001}], r"waypoints\[0\].z"),
    ([{"x": 0, "y": 0, "z": 5, "cruise_speed_m_s": 0}], "cruise_speed"),
    ([{"x": 0, "y": 0, "z": 5, "cruise_speed_m_s": 51}], "cruise_speed"),
    ([{"x": 0, "y": 0}], r"waypoints\[0\].z"),
    ([{"x": "a", "y": 0, "z": 1}], r"waypoints\[0\].x"),
])
def test_user_missions_are_validated(waypoints: list, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        Mission.from_waypoints(waypoints)


def test_user_mission_accepts_lists_and_speeds() -> None:
    m = Mission.from_waypoints([[1, 2, 3], {"x": 4, "y": 5, "z": 6, "cruise_speed_m_s": 3.5}])
    assert m.waypoints == ((1.0, 2.0, 3.0, None), (4.0, 5.0, 6.0, 3.5))
    assert Mission.from_dict(m.to_dict()) == m


def test_named_gains_and_boxes() -> None:
    assert len(GAIN_NAMES) == 15 and GAIN_NAMES[0] == "kp_pos" and GAIN_NAMES[-1] == "kd_vsp"
    manual = named_gains("manual")
    assert manual[6:9].tolist() == [20.0, 1.0, 0.01]
    assert named_gains("manual-damped")[8] == 0.2
    assert named_gains("companion-gwo")[12] == 400.0
    lo, hi = bounded_box()
    assert (lo <= manual).all() and (manual <= hi).all()
    assert wide_box()[1].max() == 1e5
    with pytest.raises(ValueError, match="gains"):
        named_gains("best")
