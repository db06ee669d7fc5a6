"""ISO 9613-1 absorption against the standard's formulas and published values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.acoustics.absorption import absorption_db_per_m

# Exact 1/3-octave midband frequencies 1000 * 10^(n/10) Hz for the octaves 63 Hz .. 8 kHz,
# the frequencies at which the standard tabulates alpha.
OCTAVES = 1000.0 * 10.0 ** (np.arange(-12, 10, 3) / 10.0)

# ISO 9613-2:1996 Table 2, alpha [dB/km] for octave bands 63 Hz..8 kHz at 101.325 kPa,
# computed by that standard from ISO 9613-1 and printed to 3 significant figures at most.
PUBLISHED = {
    (10.0, 70.0): [0.1, 0.4, 1.0, 1.9, 3.7, 9.7, 32.8, 117.0],
    (20.0, 70.0): [0.1, 0.3, 1.1, 2.8, 5.0, 9.0, 22.9, 76.6],
    (30.0, 70.0): [0.1, 0.3, 1.0, 3.1, 7.4, 12.7, 23.1, 59.3],
    (15.0, 20.0): [0.3, 0.6, 1.2, 2.7, 8.2, 28.2, 88.8, 202.0],
    (15.0, 50.0): [0.1, 0.5, 1.2, 2.2, 4.2, 10.8, 36.2, 129.0],
    (15.0, 80.0): [0.1, 0.3, 1.1, 2.4, 4.1, 8.3, 23.7, 82.8],
}


def _iso9613_1_scalar(f: float, t_c: float, hr: float, pa: float) -> float:
    """ISO 9613-1 Eq. 3-5 and B.1-B.3, written out independently with scalars (dB/m)."""
    pr, t0, t01 = 101.325, 293.15, 273.16
    t = t_c + 273.15
    psat_over_pr = 10.0 ** (-6.8346 * (t01 / t) ** 1.261 + 4.6151)
    h = hr * psat_over_pr * pr / pa
    fro = pa / pr * (24.0 + 40400.0 * h * (0.02 + h) / (0.391 + h))
    frn = pa / pr * math.sqrt(t0 / t) * (9.0 + 280.0 * h * math.exp(-4.170 * ((t / t0) ** (-1 / 3) - 1.0)))
    return 8.686 * f * f * (
        1.84e-11 * (pr / pa) * math.sqrt(t / t0)
        + (t / t0) ** -2.5 * (0.01275 * math.exp(-2239.1 / t) / (fro + f * f / fro)
                              + 0.1068 * math.exp(-3352.0 / t) / (frn + f * f / frn))
    )


@pytest.mark.parametrize("t_c, hr", [(20.0, 70.0), (10.0, 80.0), (0.0, 50.0), (35.0, 20.0), (15.0, 60.0)])
@pytest.mark.parametrize("pa", [101.325, 90.0])
def test_matches_standard_formulas_within_1_percent(t_c: float, hr: float, pa: float) -> None:
    got = absorption_db_per_m(OCTAVES, t_c, hr, pa)
    want = np.array([_iso9613_1_scalar(f, t_c, hr, pa) for f in OCTAVES])
    np.testing.assert_allclose(got, want, rtol=1e-2)
    np.testing.assert_allclose(got, want, rtol=1e-12)  # same formulas: agreement is exact


@pytest.mark.parametrize("key", sorted(PUBLISHED))
def test_matches_published_table(key: tuple[float, float]) -> None:
    t_c, hr = key
    got_db_km = 1000.0 * absorption_db_per_m(OCTAVES, t_c, hr, 101.325)
    for f, got, want in zip(OCTAVES, got_db_km, PUBLISHED[key], strict=True):
        if want >= 10.0:  # three significant figures printed: within 1 % (or the integer rounding)
            assert abs(got - want) <= max(0.01 * want, 0.5 if want >= 100.0 else 0.05), (f, got, want)
        else:  # printed to 0.1 dB/km: within 1 % plus half a unit of the last digit
            # (15 C / 80 % at 1 kHz: the formulas give 4.151, the table prints 4.1).
            assert abs(got - want) <= 0.01 * want + 0.05, (f, got, want)


def test_dry_air_absorbs_more_at_2khz_15c() -> None:
    # At 15 C the 2-4 kHz attenuation is largest in dry air (Table 2: 28.2 at 20 % vs 8.3 at 80 %).
    a = absorption_db_per_m(OCTAVES[5], 15.0, np.array([20.0, 50.0, 80.0]))
    assert a[0] > a[1] > a[2]


def test_broadcasts() -> None:
    a = absorption_db_per_m(np.array([500.0, 1000.0])[:, None], np.array([10.0, 20.0, 30.0]), 50.0)
    assert a.shape == (2, 3)
    assert np.all(a > 0)


@pytest.mark.parametrize("kwargs, name", [
    ({"rel_humidity_pct": 101.0}, "rel_humidity_pct"),
    ({"rel_humidity_pct": -1.0}, "rel_humidity_pct"),
    ({"temp_c": 80.0}, "temp_c"),
    ({"pressure_kpa": 0.0}, "pressure_kpa"),
    ({"freq_hz": -100.0}, "freq_hz"),
    ({"freq_hz": float("nan")}, "freq_hz"),
])
def test_bad_inputs_raise(kwargs: dict, name: str) -> None:
    args = {"freq_hz": 1000.0, "temp_c": 15.0, "rel_humidity_pct": 60.0, "pressure_kpa": 101.325} | kwargs
    with pytest.raises(ValueError, match=name):
        absorption_db_per_m(**args)
