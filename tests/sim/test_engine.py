"""Closed loop (sim.engine): hover, limit cycle, missions, sub-stepping, determinism, bad gains."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from sim.engine import Evaluation, evaluate, simulate_trace
from sim.gains import named_gains
from tests.sim.conftest import hover_scenario, mission_scenario


def test_damped_hover_holds_10_m_with_quiet_rotors(rotor_model: str) -> None:
    """manual-damped: climbs to 10 m, holds it within 0.1 m; RPMs agree to 1 RPM and move < 1 RPM
    per step (the companion code chatters by ~800 RPM per step)."""
    tr = simulate_trace(named_gains("manual-damped"), hover_scenario(rotor_model), 0)
    assert tr.evaluation.abort_reason is None
    steady = tr.t >= 12.0
    assert np.max(np.abs(tr.position[steady, 2] - 10.0)) < 0.1
    rpm = tr.rpm[steady]
    assert np.max(np.ptp(rpm, axis=1)) < 1.0
    assert np.max(np.abs(np.diff(rpm, axis=0))) < 1.0


def test_manual_gains_hover_shows_the_attitude_limit_cycle(rotor_model: str) -> None:
    """manual (Kd_att = 0.01, damping ratio ~0.02): altitude holds, but roll and pitch keep a limit
    cycle of about 2.3 deg peak-to-peak near 11.7 Hz (physics.md), bounded by C_a. Band: 1.5-3.5 deg,
    10-13 Hz. The attitude-oscillation cost term is what sees it."""
    sc = hover_scenario(rotor_model)
    tr = simulate_trace(named_gains("manual"), sc, 0)
    quiet = simulate_trace(named_gains("manual-damped"), sc, 0)
    steady = tr.t >= 15.0
    assert np.max(np.abs(tr.position[steady, 2] - 10.0)) < 0.1
    roll = np.degrees(tr.euler[steady, 0])
    pitch = np.degrees(tr.euler[steady, 1])
    for sig in (roll, pitch):
        assert 1.5 < np.ptp(sig) < 3.5
        spec = np.abs(np.fft.rfft(sig - sig.mean()))
        freq = np.fft.rfftfreq(sig.size, sc.sim.dt_s)
        assert 10.0 < freq[np.argmax(spec)] < 13.0
    assert tr.evaluation.raw["attitude_oscillation"] > 10 * quiet.evaluation.raw["attitude_oscillation"]


@pytest.mark.parametrize(("mission", "lo", "hi"),
                         [("training_composite", 73.0, 90.0), ("unseen_test", 60.0, 74.0)])
def test_manual_baseline_completes_the_missions(rotor_model: str, mission: str, lo: float, hi: float) -> None:
    """Without turbulence the manual gains reach every waypoint; times within ~10 % of the
    prototype's ~81 s and ~67 s (physics.md; companion code: 80.5 s and 65.4 s)."""
    ev = evaluate(named_gains("manual")[None], mission_scenario(rotor_model, mission), [0])[0]
    assert ev.abort_reason is None
    assert ev.metrics["waypoints_reached"] == ev.metrics["n_waypoints"]
    assert lo < ev.metrics["mission_time_s"] < hi
    assert ev.terms["completion"] == 0.0 and ev.metrics["final_distance_m"] < 2.0


def test_four_and_eight_substeps_agree(rotor_model: str) -> None:
    """Tolerance: 1 mm in position and 0.05 deg in attitude over the whole training mission."""
    g = named_gains("manual")
    a = simulate_trace(g, mission_scenario(rotor_model, substeps=4), 0)
    b = simulate_trace(g, mission_scenario(rotor_model, substeps=8), 0)
    assert a.t.size == b.t.size
    assert np.max(np.abs(a.position - b.position)) < 1e-3
    assert np.degrees(np.max(np.abs(a.euler - b.euler))) < 0.05
    assert abs(a.evaluation.cost / b.evaluation.cost - 1.0) < 1e-4


def test_trace_evaluation_equals_evaluate(rotor_model: str) -> None:
    sc = mission_scenario(rotor_model, "unseen_test", turbulence=True)
    g = named_gains("manual")
    tr = simulate_trace(g, sc, 11)
    ev = evaluate(g[None], sc, [11])[0]
    assert tr.evaluation == ev
    assert tr.t.size == round(ev.metrics["mission_time_s"] / sc.sim.dt_s)
    assert np.all(np.diff(tr.waypoint_index) >= 0)
    assert np.std(tr.wind, axis=0).min() > 0.05  # gusts really act


def test_batch_equals_single_and_is_deterministic(rotor_model: str) -> None:
    sc = mission_scenario(rotor_model, "unseen_test", turbulence=True)
    rng = np.random.default_rng(0)
    g = named_gains("manual")[None] * rng.uniform(0.7, 1.3, size=(6, 15))
    seeds = np.array([0, 1, 2, 3, 3, 5])
    batch = evaluate(g, sc, seeds)
    again = evaluate(g, sc, seeds)
    singles = [evaluate(g[i:i + 1], sc, seeds[i:i + 1])[0] for i in range(len(seeds))]
    for x, y, z in zip(batch, again, singles, strict=True):
        assert x.to_dict() | {"wall_time_s": 0} == y.to_dict() | {"wall_time_s": 0}
        assert x == z  # bit-identical cost, terms, raw, metrics (wall time excluded)
    assert batch[0].cost != batch[1].cost  # different seeds and gains, different flights


def test_turbulence_seed_changes_the_flight_unless_fixed(rotor_model: str) -> None:
    import dataclasses

    sc = mission_scenario(rotor_model, "unseen_test", turbulence=True)
    g = np.repeat(named_gains("manual")[None], 2, axis=0)
    a, b = evaluate(g, sc, [1, 2])
    assert a.cost != b.cost
    fixed = sc.replace(turbulence=dataclasses.replace(sc.turbulence, seed_mode="fixed", fixed_seed=9))
    c, d = evaluate(g, fixed, [1, 2])
    assert c.cost == d.cost


@pytest.mark.slow
def test_same_result_in_another_process(rotor_model: str) -> None:
    sc = mission_scenario(rotor_model, "unseen_test", turbulence=True)
    ev = evaluate(named_gains("manual")[None], sc, [5])[0]
    code = ("import json; from sim.engine import evaluate; from sim.gains import named_gains; "
            "from sim.params import Scenario; import sys; "
            "sc = Scenario.from_dict(json.loads(sys.stdin.read())); "
            "print(json.dumps(evaluate(named_gains('manual')[None], sc, [5])[0].to_dict()))")
    out = subprocess.run([sys.executable, "-c", code], input=json.dumps(sc.to_dict()), capture_output=True,
                         text=True, check=True, timeout=300)
    other = Evaluation.from_dict(json.loads(out.stdout.strip().splitlines()[-1]))
    assert other == ev


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, -1.0, 1e12])
@pytest.mark.parametrize("index", [0, 6, 8, 14])
def test_bad_gains_give_a_finite_penalty_with_a_reason(rotor_model: str, bad: float, index: int) -> None:
    sc = mission_scenario(rotor_model, "unseen_test")
    g = named_gains("manual")
    g[index] = bad
    ev = evaluate(g[None], sc, [0])[0]
    assert math.isfinite(ev.cost) and ev.cost > 0
    assert all(math.isfinite(v) for v in ev.terms.values())
    json.dumps(ev.to_dict(), allow_nan=False)
    if not (bad >= 0 and math.isfinite(bad)):
        assert ev.abort_reason == "invalid_gains"
        assert ev.cost > 1000.0
    baseline = evaluate(named_gains("manual")[None], sc, [0])[0]
    if ev.abort_reason is not None:
        assert ev.cost > baseline.cost


def test_extreme_gain_vectors_never_raise(rotor_model: str) -> None:
    sc = mission_scenario(rotor_model, "unseen_test", turbulence=True)
    g = np.array([np.full(15, 1e12), np.zeros(15), np.full(15, 1e5), np.full(15, 1e-9),
                  named_gains("companion-gwo")])
    evs = evaluate(g, sc, np.arange(5))
    for ev in evs:
        assert math.isfinite(ev.cost)
    assert evs[1].abort_reason == "no_movement" and evs[1].terms["no_movement"] == 1000.0
    # companion GWO: Kd_vsp / m = 3.3 > 1 makes the thrust chatter; the cost sees it
    manual = evaluate(named_gains("manual")[None], sc, [4])[0]
    assert evs[4].raw["thrust_oscillation"] > 50 * manual.raw["thrust_oscillation"]


def test_bad_arguments_raise_naming_them(rotor_model: str) -> None:
    sc = mission_scenario(rotor_model, "unseen_test")
    with pytest.raises(ValueError, match="gains"):
        evaluate(np.zeros((2, 14)), sc, [0, 1])
    with pytest.raises(ValueError, match="seeds"):
        evaluate(np.zeros((2, 15)), sc, [0])
    with pytest.raises(TypeError, match="scenario"):
        evaluate(np.zeros((1, 15)), {"mission": "x"}, [0])  # type: ignore[arg-type]


def test_evaluation_terms_sum_to_cost_and_round_trip(rotor_model: str) -> None:
    ev = evaluate(named_gains("manual")[None], mission_scenario(rotor_model, "unseen_test"), [0])[0]
    assert math.fsum(ev.terms.values()) == pytest.approx(ev.cost, rel=1e-12)
    assert Evaluation.from_dict(json.loads(json.dumps(ev.to_dict()))) == ev
    assert ev.metrics["mean_swl_db"] > 0 and ev.metrics["mean_power_w"] > 100


def test_yaw_setpoint_frame_and_derivative_filter_still_fly(rotor_model: str) -> None:
    """With the yaw target at 90 deg the velocity error is rotated into the setpoint frame (as PX4)
    and the mission still completes in about the same time; a derivative filter is optional."""
    import dataclasses

    base = mission_scenario(rotor_model, "unseen_test")
    g = named_gains("manual-damped")
    ref = evaluate(g[None], base, [0])[0]
    yawed = base.replace(controller=dataclasses.replace(base.controller, yaw_setpoint_rad=math.pi / 2))
    tr = simulate_trace(g, yawed, 0)
    assert tr.evaluation.abort_reason is None
    assert abs(tr.evaluation.metrics["mission_time_s"] - ref.metrics["mission_time_s"]) < 5.0
    assert abs(np.degrees(tr.euler[-1, 2]) - 90.0) < 2.0
    filtered = base.replace(controller=dataclasses.replace(base.controller, derivative_filter_tau_s=0.02))
    ev = evaluate(g[None], filtered, [0])[0]
    assert ev.abort_reason is None and ev.cost != ref.cost


@pytest.mark.slow
def test_compiled_kernel_matches_the_interpreted_python(rotor_model: str) -> None:
    """The same kernel source run by the Python interpreter (NUMBA_DISABLE_JIT=1) gives the same
    flight: guards against compiled-only behaviour (integer/float mix-ups, silent NaN handling)."""
    import os

    m = {"waypoints": [{"x": 3, "y": -2, "z": 4}], "name": "short"}
    d = mission_scenario(rotor_model, "unseen_test", turbulence=True).to_dict()
    d["mission"] = m
    d["sim"]["horizon_s"] = 3.0
    code = ("import json, sys; from sim.engine import evaluate; from sim.gains import named_gains; "
            "from sim.params import Scenario; sc = Scenario.from_dict(json.loads(sys.stdin.read())); "
            "print(json.dumps(evaluate(named_gains('manual')[None], sc, [2])[0].to_dict()))")
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    out = subprocess.run([sys.executable, "-c", code], input=json.dumps(d), capture_output=True, text=True,
                         check=True, timeout=600, env=env)
    interpreted = Evaluation.from_dict(json.loads(out.stdout.strip().splitlines()[-1]))
    from sim.params import Scenario

    compiled = evaluate(named_gains("manual")[None], Scenario.from_dict(d), [2])[0]
    assert interpreted.abort_reason == compiled.abort_reason
    for key, value in compiled.raw.items():
        assert interpreted.raw[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
    for key, value in compiled.metrics.items():
        assert interpreted.metrics[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key


def test_cost_accumulators_agree_with_the_trace(rotor_model: str) -> None:
    """Energy, noise integral, attitude total variation and overshoot recomputed from the logged
    series (integrals as sums x dt, so they do not depend on a logging rate)."""
    import dataclasses

    from sim.missions import Mission

    m = Mission.from_waypoints([{"x": 20, "y": 0, "z": 5}], name="dash")
    sc = mission_scenario(rotor_model).replace(mission=m)
    sc = sc.replace(sim=dataclasses.replace(sc.sim, end_radius_m=0.0, horizon_s=20.0))
    tr = simulate_trace(named_gains("manual-damped"), sc, 0)
    raw, dt = tr.evaluation.raw, sc.sim.dt_s
    assert raw["power"] == pytest.approx(np.sum(tr.power) * dt, rel=1e-12)
    s = tr.swl_db
    assert raw["noise"] == pytest.approx(np.sum(s**12) * dt + s.max(), rel=1e-9)
    tv = np.sum(np.abs(np.diff(tr.euler[:, 0])) + np.abs(np.diff(tr.euler[:, 1])))
    assert tv <= raw["attitude_oscillation"] < tv + 0.01  # the kernel also counts the last step
    # single waypoint along +x from the start (approach direction (20, 0, 5)/|.|)
    u = np.array([20.0, 0.0, 5.0]) / np.linalg.norm([20.0, 0.0, 5.0])
    excess = (tr.position - np.array([20.0, 0.0, 5.0])) @ u
    assert raw["overshoot"] == pytest.approx(max(0.0, excess.max()), abs=1e-9)
    assert raw["overshoot"] > 0.01  # this controller does overshoot a 20 m dash
    assert raw["mission_time"] == pytest.approx(20.0)


def test_concurrent_calls_from_threads_are_safe(rotor_model: str) -> None:
    """Two threads evaluating at once (an API server, say) get the same results as one by one."""
    from concurrent.futures import ThreadPoolExecutor

    sc = mission_scenario(rotor_model, "unseen_test")
    g = named_gains("manual")[None]
    ref = evaluate(g, sc, [0])[0]
    with ThreadPoolExecutor(max_workers=3) as pool:
        results = list(pool.map(lambda _: evaluate(g, sc, [0])[0], range(6)))
    assert all(r == ref for r in results)
