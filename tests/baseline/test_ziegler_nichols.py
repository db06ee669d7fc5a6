"""The automated Ziegler-Nichols baseline: oscillation analysis against analytic signals, and the
whole procedure on the simulator (paper Section 3.1)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from services.baseline.ziegler_nichols import analyse_oscillation, probe
from services.catalog import ensure_ziegler_nichols, save_ziegler_nichols
from services.store import Store, queries
from services.studies.service import create_study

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
def test_computed_once_outside_writes_saved_by_the_cli_and_used_by_studies(
    sqlite_store: Store, sqlite_url: str, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import services.baseline.ziegler_nichols as zn
    from services.cli import main
    from sim.gains import named_gains

    # A "ziegler-nichols" warm start with nothing stored: computed once, with no write lock held.
    real = zn.ziegler_nichols
    held: list[bool] = []

    def watched(*args, **kwargs):  # type: ignore[no-untyped-def]
        held.append(sqlite_store._write_lock._is_owned())  # type: ignore[union-attr]
        return real(*args, **kwargs)

    monkeypatch.setattr(zn, "ziegler_nichols", watched)
    first = ensure_ziegler_nichols(sqlite_store)
    assert ensure_ziegler_nichols(sqlite_store) == first and held == [False]
    monkeypatch.setattr(zn, "ziegler_nichols", real)

    assert main(["baseline", "ziegler-nichols", "--json", "--save", "--db", sqlite_url]) == 0
    out = json.loads(capsys.readouterr().out)
    assert list(out["loops"]) == ["att", "vsp", "hsp", "alt", "pos"]   # inner to outer
    for r in out["loops"].values():
        assert r["kp"] == pytest.approx(0.6 * r["K_u"])
        assert r["ki"] == pytest.approx(r["kp"] / (r["T_u_s"] / 2))
        assert r["kd"] == pytest.approx(r["kp"] * r["T_u_s"] / 8)
        assert r["amplitude_ratio"] >= 0.95   # K_u is on the sustained side
    assert np.isfinite(out["cost"]["ziegler_nichols"]) and np.isfinite(out["cost"]["manual"])
    assert out["cost"]["manual"] == pytest.approx(float(_manual_cost()))
    # Deterministic: the saved gains are the ones computed on demand, in the same single row.
    assert out["gain_vector"] == first
    with sqlite_store.transaction() as s:
        rows, n = queries.list_controllers(s, source="ziegler-nichols")
    assert n == 1 and rows[0].id == out["controller"]["id"] and rows[0].gains == first
    # K_u is the stability boundary of that loop: 10 % below it the oscillation decays
    # (vsp was tested with the tuned att loop and every other loop at the manual gains)
    g = named_gains("manual")
    g[6:9] = [out["loops"]["att"][k] for k in ("kp", "ki", "kd")]
    vsp = out["loops"]["vsp"]
    assert probe(g, "vsp", vsp["K_u"]).sustained
    assert not probe(g, "vsp", 0.9 * vsp["K_u"]).sustained


def test_a_ziegler_nichols_warm_start_uses_the_stored_controller(
    sqlite_store: Store, monkeypatch: pytest.MonkeyPatch
) -> None:
    import services.baseline.ziegler_nichols as zn

    def refuse(*args, **kwargs):  # type: ignore[no-untyped-def]
        raise AssertionError("the procedure ran although its gains are stored")

    monkeypatch.setattr(zn, "ziegler_nichols", refuse)
    stored = [0.5 + 0.01 * i for i in range(15)]
    with sqlite_store.transaction(write=True) as s:
        save_ziegler_nichols(s, stored)
    assert ensure_ziegler_nichols(sqlite_store) == stored
    spec = {"name": "zn", "algorithm": "random", "warm_start": "ziegler-nichols"}
    spec["budget"] = {"max_evaluations": 2}
    with sqlite_store.transaction(write=True) as s:
        study = create_study(s, spec)
        assert study.warm_start_gains == stored
        # Saving new gains later never changes a stored study's warm start.
        save_ziegler_nichols(s, [1.0] * 15)
    with sqlite_store.transaction() as s:
        assert queries.get_study(s, study.id).warm_start_gains == stored
        assert queries.ziegler_nichols_controller(s).gains == [1.0] * 15


def test_save_refuses_variants_of_the_procedure(sqlite_url: str, capsys: pytest.CaptureFixture[str]) -> None:
    from services.cli import main

    assert main(["baseline", "ziegler-nichols", "--save", "--hold", "manual", "--db", sqlite_url]) == 2
    assert "--save" in capsys.readouterr().err
