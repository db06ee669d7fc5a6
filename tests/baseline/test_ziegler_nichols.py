"""The automated Ziegler-Nichols baseline: oscillation analysis against analytic signals, and the
whole procedure on the simulator (paper Section 3.1)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from services.baseline.ziegler_nichols import analyse_oscillation, probe

T = np.arange(0.0, 20.0, 0.008)


@pytest.mark.parametrize("ratio", [0.5, 0.9, 1.0, 1.1])
def test_amplitude_ratio_and_period_of_exponential_sinusoids(ratio: float) -> None:
    period = 0.8
    y = 0.3 * ratio ** (T / period) * np.sin(2 * np.pi * T / period + 0.3) + 2.0 + 0.01 * T  # offset, drift
    o = analyse_oscillation(T, y, (2.0, 20.0), decay_tolerance=0.05)
    assert o.ratio == pytest.approx(ratio, rel=0.03)  # the linear detrend biases fast decays a little
    assert o.period_s == pytest.approx(period, rel=0.05)
    assert o.sustained is (ratio >= 0.95)


def test_no_oscillation_is_not_sustained() -> None:
    y = 1.0 - np.exp(-T / 2.0)  # first-order step response
    o = analyse_oscillation(T, y, (2.0, 20.0))
    assert not o.sustained and math.isnan(o.ratio)
    tiny = 1e-6 * np.sin(2 * np.pi * T)
    assert not analyse_oscillation(T, tiny, (2.0, 20.0)).sustained


def _manual_cost() -> float:
    from sim.engine import evaluate
    from sim.gains import named_gains
    from sim.params import Scenario

    return evaluate(named_gains("manual")[None], Scenario.default(), [0])[0].cost


@pytest.mark.slow
def test_cli_runs_the_procedure_and_applies_the_rule(capsys: pytest.CaptureFixture[str]) -> None:
    from services.cli import main
    from sim.gains import named_gains

    assert main(["baseline", "ziegler-nichols", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert list(out["loops"]) == ["att", "vsp", "hsp", "alt", "pos"]   # inner to outer
    for r in out["loops"].values():
        assert r["kp"] == pytest.approx(0.6 * r["K_u"])
        assert r["ki"] == pytest.approx(r["kp"] / (r["T_u_s"] / 2))
        assert r["kd"] == pytest.approx(r["kp"] * r["T_u_s"] / 8)
        assert r["amplitude_ratio"] >= 0.95   # K_u is on the sustained side
    assert np.isfinite(out["cost"]["ziegler_nichols"]) and np.isfinite(out["cost"]["manual"])
    assert out["cost"]["manual"] == pytest.approx(float(_manual_cost()))
    # K_u is the stability boundary of that loop: 10 % below it the oscillation decays
    # (vsp was tested with the tuned att loop and every other loop at the manual gains)
    g = named_gains("manual")
    g[6:9] = [out["loops"]["att"][k] for k in ("kp", "ki", "kd")]
    vsp = out["loops"]["vsp"]
    assert probe(g, "vsp", vsp["K_u"]).sustained
    assert not probe(g, "vsp", 0.9 * vsp["K_u"]).sustained
