"""Ground noise map: fast path against a direct Eq. 16 evaluation, culling, and a real trace."""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest

from sim.acoustics.absorption import absorption_db_per_m
from sim.acoustics.bands import band_frequencies
from sim.acoustics.data import load_emission_data
from sim.acoustics.emission import load_dnn
from sim.acoustics.inloop import default_swl_table
from sim.acoustics.noise_map import ground_noise_map, receiver_spectra
from sim.acoustics.propagation import band_spl_db, body_down_axis, broadband_db, radiation_angle
from sim.params import NoiseSettings


def _trace(pos, euler, rpm) -> SimpleNamespace:
    pos = np.atleast_2d(np.asarray(pos, float))
    n = pos.shape[0]
    return SimpleNamespace(t=np.arange(n) * 0.008, position=pos,
                           euler=np.broadcast_to(np.asarray(euler, float), (n, 3)).copy(),
                           rpm=np.broadcast_to(np.asarray(rpm, float), (n, 4)).copy())


def _direct_spl(src, euler, rpm, rec, settings) -> tuple[float, float]:
    """Eq. 16 from the DNN itself, per band and rotor, independent of the tables."""
    t = default_swl_table()
    zeta = radiation_angle(body_down_axis(np.asarray(euler, float)), np.asarray(src, float), rec)
    ref = load_emission_data().reference_rpm
    whole = load_dnn().predict(zeta, ref)  # whole drone at the data's hover reference
    per_rotor = whole - 10 * np.log10(4) + 50 * np.log10(np.asarray(rpm, float)[:, None] / t.anchor_rpm)
    lw = 10 * np.log10(np.sum(10 ** (per_rotor / 10), axis=0))
    alpha = absorption_db_per_m(band_frequencies(), settings.temperature_c, settings.relative_humidity_pct,
                                settings.pressure_kpa)
    lp = band_spl_db(lw, float(np.linalg.norm(rec - np.asarray(src, float))), alpha)
    return float(broadband_db(lp)), float(broadband_db(lp, a_weighted=True))


@pytest.mark.parametrize("euler", [(0.0, 0.0, 0.0), (0.3, -0.2, 0.7)])
def test_map_matches_direct_propagation(euler) -> None:
    s = NoiseSettings()
    src, rpm = (51.0, 51.0, 10.0), (2600.0, 2400.0, 2550.0, 2450.0)
    m = ground_noise_map(_trace([src], euler, rpm), s)
    for i, j in [(25, 25), (28, 25), (25, 20), (30, 29)]:
        rec = np.array([m.x_m[i], m.y_m[j], 0.0])
        want_z, want_a = _direct_spl(src, euler, rpm, rec, s)
        assert m.lmax_db[i, j] == pytest.approx(want_z, abs=0.15)
        assert m.lmax_dba[i, j] == pytest.approx(want_a, abs=0.15)
        assert m.leq_db[i, j] == pytest.approx(m.lmax_db[i, j])  # one step: mean = max


def test_culling_radius_and_time_average() -> None:
    s = NoiseSettings()
    # Step 1 above (51, 51); step 2 far off the grid: Leq over 2 steps = Lmax - 3.01 dB.
    m = ground_noise_map(_trace([(51.0, 51.0, 20.0), (500.0, 500.0, 20.0)], (0, 0, 0), 2500.0), s)
    xx, yy = np.meshgrid(m.x_m, m.y_m, indexing="ij")
    inside = (xx - 51.0) ** 2 + (yy - 51.0) ** 2 <= s.culling_radius_m**2
    assert np.array_equal(m.heard_steps > 0, inside)
    assert np.all(np.isnan(m.leq_db[~inside])) and np.all(np.isfinite(m.leq_db[inside]))
    np.testing.assert_allclose(m.leq_db[inside], m.lmax_db[inside] - 10 * np.log10(2.0), atol=1e-9)
    assert m.mean_spl_db == pytest.approx(np.mean(m.lmax_db[inside]))
    assert m.mean_spl_dba < m.mean_spl_db
    assert m.leq_db.shape == (50, 50)


def test_directivity_flag_does_not_double_count() -> None:
    tr = _trace([(40.0, 45.0, 8.0)], (0.1, 0.0, 0.0), 2500.0)
    a = ground_noise_map(tr, NoiseSettings())
    b = ground_noise_map(tr, dataclasses.replace(NoiseSettings(), directivity=True))
    np.testing.assert_allclose(a.lmax_db, b.lmax_db, atol=1e-6, equal_nan=True)


def test_higher_rpm_is_louder_everywhere() -> None:
    s = NoiseSettings()
    lo = ground_noise_map(_trace([(50.0, 50.0, 15.0)], (0, 0, 0), 2000.0), s)
    hi = ground_noise_map(_trace([(50.0, 50.0, 15.0)], (0, 0, 0), 2800.0), s)
    heard = lo.heard_steps > 0
    np.testing.assert_allclose(hi.lmax_db[heard] - lo.lmax_db[heard], 50 * np.log10(2800 / 2000), atol=1e-6)


def test_bad_settings() -> None:
    tr = _trace([(50.0, 50.0, 15.0)], (0, 0, 0), 2500.0)
    with pytest.raises(ValueError, match="grid_size_m"):
        ground_noise_map(tr, dataclasses.replace(NoiseSettings(), grid_size_m=101.0))
    with pytest.raises(TypeError, match="NoiseSettings"):
        ground_noise_map(tr, object())


@pytest.mark.slow
def test_real_trace_indicators() -> None:
    # a broken simulator or missing rotor weights fail here: never a skip
    from sim.engine import simulate_trace
    from sim.gains import named_gains
    from sim.params import Scenario

    scenario = Scenario.default("unseen_test")
    trace = simulate_trace(named_gains("manual"), scenario, 0)
    m = ground_noise_map(trace, scenario.noise)
    assert np.isfinite(m.mean_spl_db) and np.isfinite(m.mean_spl_dba) and np.isfinite(m.mean_swl_db)
    # The simulator's in-loop SWL series is this package's table at the tilt angle.
    assert m.mean_swl_db == pytest.approx(float(np.mean(trace.swl_db)), abs=1e-6)
    assert np.nanmax(m.lmax_db) < m.mean_swl_db  # received levels are below the source level
    assert math.isclose(m.duration_s, trace.t[-1] - trace.t[0] + 0.008, rel_tol=1e-9)


def test_receiver_spectra_agree_with_the_map() -> None:
    s = NoiseSettings()
    tr = _trace([(30.0, 70.0, 12.0)], (0.0, 0.25, 0.3), (2500.0, 2600.0, 2400.0, 2550.0))
    m = ground_noise_map(tr, s)
    r = receiver_spectra(tr, 0, s)
    assert r.band_db.shape == (r.xy_m.shape[0], 63)
    assert r.xy_m.shape[0] == int((m.heard_steps > 0).sum())
    ix = np.rint((r.xy_m[:, 0] - m.x_m[0]) / s.cell_size_m).astype(int)
    iy = np.rint((r.xy_m[:, 1] - m.y_m[0]) / s.cell_size_m).astype(int)
    np.testing.assert_allclose(r.broadband_db, m.lmax_db[ix, iy], atol=0.05)
    np.testing.assert_allclose(r.broadband_dba, m.lmax_dba[ix, iy], atol=0.05)
    with pytest.raises(IndexError, match="step"):
        receiver_spectra(tr, 5, s)


_MAP_DIGEST = """
import hashlib, numpy as np
from sim.acoustics.noise_map import ground_noise_map
from sim.engine import simulate_trace
from sim.gains import named_gains
from sim.params import Scenario
scenario = Scenario.default("unseen_test")
m = ground_noise_map(simulate_trace(named_gains("manual"), scenario, 0), scenario.noise)
maps = (m.leq_db, m.lmax_db, m.leq_dba)
print(hashlib.sha256(b"".join(np.ascontiguousarray(a).tobytes() for a in maps)).hexdigest())
"""


@pytest.mark.slow
def test_noise_map_does_not_depend_on_the_blas_thread_count() -> None:
    # A 1-thread worker and a 2-thread API process must draw the same map to the last bit
    # (OpenBLAS blocks a product's sums by thread count; sim._blas holds the products to one thread).
    import subprocess
    import sys

    from services.studies.testing import REPO, python_env

    digests = {
        threads: subprocess.run(
            [sys.executable, "-c", _MAP_DIGEST], cwd=REPO, env=python_env(OPENBLAS_NUM_THREADS=threads),
            capture_output=True, text=True, check=True, timeout=600,
        ).stdout.strip()
        for threads in ("1", "2")
    }
    assert len(set(digests.values())) == 1, digests
