"""The energetic noise measure (sim.params.NoiseObjective) and the energetic mean SWL indicator.

Independent truths: a sound power integrated over the whole sphere does not depend on the
direction the vehicle tilts; the emission table's RPM dependence is a pure level shift, so the
sphere average shifts by the same dB; energies add as 10^(L/10), recomputed here from the logged
trace; the calibration puts the manual baseline's term at the paper's noise magnitude (13).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from hushtune.errors import FieldError
from sim import _kernel
from sim.engine import _pack, _swl_arrays, _swl_sphere, evaluate, simulate_trace
from sim.gains import named_gains
from sim.missions import load_mission
from sim.params import NoiseObjective, Scenario, TurbulenceSettings

ENERGETIC = NoiseObjective(measure="energetic")


def _scenario(mission: str = "unseen_test", objective: NoiseObjective = ENERGETIC) -> Scenario:
    return Scenario(
        mission=load_mission(mission), turbulence=TurbulenceSettings(enabled=False), noise_objective=objective
    )


@pytest.mark.parametrize("rpm", [[2500.0] * 4, [2400.0, 2550.0, 2610.0, 2790.0]])
def test_sphere_power_does_not_change_with_tilt_where_the_paper_level_does(rpm: list[float]) -> None:
    sa = _pack(_scenario())
    r = np.array(rpm)
    tilts = (0.0, 20.0, 25.5, 30.0)
    paper = [_kernel._source_swl_db(r, math.cos(math.radians(d)), sa) for d in tilts]
    sphere = [
        _kernel._sphere_power(*_kernel._source_power(r, math.cos(math.radians(d)), sa), sa) for d in tilts
    ]
    assert paper[0] - paper[-1] > 1.0  # the paper's level falls as the loud downward lobe tilts away
    # the whole sphere's power: the sum of each rotor's sphere-averaged level (grid RPMs: no interpolation)
    rpm_step = _swl_arrays()[2]
    want = sum(10.0 ** (_swl_sphere()[round(x / rpm_step)] / 10.0) for x in rpm)
    assert sphere == pytest.approx([want] * len(tilts), rel=1e-12)


def test_the_table_is_separable_so_one_angle_gain_serves_every_rpm() -> None:
    """L(zeta, RPM) = a(zeta) + b(RPM): what lets the kernel take the sphere power from one lookup."""
    swl, _, _ = _swl_arrays()
    shift = swl - swl[:, [250]]  # every column against the 2500 RPM one
    assert np.ptp(shift, axis=0).max() < 1e-9


@pytest.mark.parametrize("gains", ["manual", "companion-gwo"])
def test_energetic_term_and_mean_equal_the_trace_summed_as_energies(gains: str) -> None:
    sc = _scenario()
    tr = simulate_trace(named_gains(gains), sc, 0)
    dt = sc.sim.dt_s
    grid = np.arange(_swl_sphere().size) * _pack(sc).swl_rpm_step
    power_pw = np.sum(10.0 ** (np.interp(tr.rpm, grid, _swl_sphere()) / 10.0), axis=1)
    energy_j = float(np.sum(power_pw) * dt * 1e-12)
    ev = tr.evaluation
    assert ev.raw["noise"] == pytest.approx(energy_j, rel=1e-9)
    assert ev.indicators["source_sound_energy_j"] == pytest.approx(energy_j, rel=1e-9)
    energetic_mean = 10.0 * math.log10(float(np.mean(10.0 ** (tr.swl_db / 10.0))))
    assert ev.indicators["mean_swl_energetic_db"] == pytest.approx(energetic_mean, abs=1e-9)
    assert ev.metrics["mean_swl_db"] == pytest.approx(float(np.mean(tr.swl_db)), abs=1e-9)
    # an energetic mean is never below the arithmetic one (Jensen), equal only for a constant level
    assert ev.indicators["mean_swl_energetic_db"] > ev.metrics["mean_swl_db"]


def test_chatter_costs_its_energy_difference() -> None:
    """The companion code's chattering gains: the term grows by the ratio of radiated energies."""
    sc = _scenario()
    calm, chatter = (evaluate(named_gains(g)[None], sc, [0])[0] for g in ("manual", "companion-gwo"))
    ratio = chatter.indicators["source_sound_energy_j"] / calm.indicators["source_sound_energy_j"]
    assert chatter.terms["noise"] / calm.terms["noise"] == pytest.approx(ratio, rel=1e-12)
    paper = _scenario(objective=NoiseObjective())
    p_calm, p_chatter = (evaluate(named_gains(g)[None], paper, [0])[0] for g in ("manual", "companion-gwo"))
    # the same flights, the same energies; only the cost's noise term is defined differently
    assert p_chatter.indicators["source_sound_energy_j"] == chatter.indicators["source_sound_energy_j"]
    assert p_calm.terms["noise"] != calm.terms["noise"]


def test_calibrated_weight_gives_the_baseline_the_paper_noise_magnitude() -> None:
    ev = evaluate(named_gains("manual")[None], _scenario("training_composite"), [0])[0]
    assert ev.terms["noise"] == pytest.approx(13.0, rel=1e-9)
    heavier = _scenario("training_composite", NoiseObjective(measure="energetic", weight=2.0))
    ev2 = evaluate(named_gains("manual")[None], heavier, [0])[0]
    assert ev2.terms["noise"] == pytest.approx(2.0 * ev.raw["noise"], rel=1e-12)
    others = [t for t in ev.terms if t != "noise"]
    assert [ev.terms[t] for t in others] == [ev2.terms[t] for t in others]


def test_the_paper_measure_is_the_default_and_leaves_the_scenario_key_alone() -> None:
    sc = Scenario(mission=load_mission("unseen_test"))
    assert sc.noise_objective == NoiseObjective() and "noise_objective" not in sc.to_dict()
    energetic = dataclasses.replace(sc, noise_objective=ENERGETIC)
    d = energetic.to_dict()
    assert d["noise_objective"] == {"measure": "energetic", "weight": None}
    assert Scenario.from_dict(d) == energetic and energetic.key() != sc.key()


def test_bad_settings_name_the_field() -> None:
    with pytest.raises(FieldError, match="measure"):
        NoiseObjective(measure="loudness")
    with pytest.raises(FieldError, match="weight"):
        NoiseObjective(measure="p_norm", weight=1.0)
    with pytest.raises(FieldError, match="weight"):
        NoiseObjective(measure="energetic", weight=-1.0)
