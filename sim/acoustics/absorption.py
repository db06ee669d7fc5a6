"""ISO 9613-1:1993 atmospheric absorption (paper Appendix D, Eq. D.1-D.5).

Done as the standard writes it, not as the companion code did (physics.md,
defects list): the molar concentration of water vapour h is in PERCENT, from the
standard's saturation-pressure formula

    psat / pr = 10^C,  C = -6.8346 (T01 / T)^1.261 + 4.6151,  T01 = 273.16 K,
    h = h_r (psat / pr) / (pa / pr)       (h_r relative humidity in %),

the relaxation frequencies

    frO = (pa/pr) (24 + 4.04e4 h (0.02 + h) / (0.391 + h)),
    frN = (pa/pr) (T/T0)^(-1/2) (9 + 280 h exp(-4.170 ((T/T0)^(-1/3) - 1))),

and the attenuation coefficient

    alpha = 8.686 f^2 [1.84e-11 (pa/pr)^-1 (T/T0)^(1/2)
            + (T/T0)^(-5/2) (0.01275 e^(-2239.1/T) / (frO + f^2/frO)
                             + 0.1068 e^(-3352.0/T) / (frN + f^2/frN))]   dB/m,

with pr = 101.325 kPa and T0 = 293.15 K.
"""

from __future__ import annotations

import numpy as np

P_REF_KPA = 101.325
"""Reference ambient pressure pr [kPa]."""
T_REF_K = 293.15
"""Reference air temperature T0 [K]."""
T_TRIPLE_K = 273.16
"""Triple-point isotherm temperature T01 [K] of the saturation-pressure formula."""


def _check(name: str, value: np.ndarray, lo: float, hi: float, lo_open: bool = False) -> None:
    if not np.all(np.isfinite(value)):
        raise ValueError(f"{name} must be finite")
    bad_lo = np.any(value <= lo) if lo_open else np.any(value < lo)
    if bad_lo or np.any(value > hi):
        interval = f"({lo}, {hi}]" if lo_open else f"[{lo}, {hi}]"
        raise ValueError(f"{name} must lie in {interval}, got min {np.min(value)} max {np.max(value)}")


def absorption_db_per_m(
    freq_hz: np.ndarray | float,
    temp_c: np.ndarray | float = 15.0,
    rel_humidity_pct: np.ndarray | float = 60.0,
    pressure_kpa: np.ndarray | float = P_REF_KPA,
) -> np.ndarray:
    """Pure-tone atmospheric absorption coefficient alpha [dB/m] (ISO 9613-1 Eq. 3-5, B.1-B.3).

    All arguments broadcast against each other (numpy rules).

    Args:
        freq_hz: frequency [Hz], > 0 (use the bands' real centre frequencies).
        temp_c: air temperature [deg C], in [-60, 60] (beyond the standard's -20..50 range
            the formula is extrapolated; outside -60..60 it is refused).
        rel_humidity_pct: relative humidity [%], in [0, 100].
        pressure_kpa: ambient pressure [kPa], in (0, 200].

    Returns:
        alpha [dB/m], the broadcast shape of the arguments.

    Raises:
        ValueError: naming the argument that is out of range or not finite.
    """
    f = np.asarray(freq_hz, dtype=np.float64)
    tc = np.asarray(temp_c, dtype=np.float64)
    hr = np.asarray(rel_humidity_pct, dtype=np.float64)
    pa = np.asarray(pressure_kpa, dtype=np.float64)
    _check("freq_hz", f, 0.0, np.inf, lo_open=True)
    _check("temp_c", tc, -60.0, 60.0)
    _check("rel_humidity_pct", hr, 0.0, 100.0)
    _check("pressure_kpa", pa, 0.0, 200.0, lo_open=True)

    t = tc + 273.15
    p_rel = pa / P_REF_KPA
    c = -6.8346 * (T_TRIPLE_K / t) ** 1.261 + 4.6151
    h = hr * 10.0**c / p_rel  # molar concentration of water vapour [%]
    t_rel = t / T_REF_K
    fr_o = p_rel * (24.0 + 4.04e4 * h * (0.02 + h) / (0.391 + h))
    fr_n = p_rel * t_rel**-0.5 * (9.0 + 280.0 * h * np.exp(-4.170 * (t_rel ** (-1.0 / 3.0) - 1.0)))
    f2 = f * f
    return (
        8.686
        * f2
        * (
            1.84e-11 / p_rel * t_rel**0.5
            + t_rel**-2.5
            * (
                0.01275 * np.exp(-2239.1 / t) / (fr_o + f2 / fr_o)
                + 0.1068 * np.exp(-3352.0 / t) / (fr_n + f2 / fr_n)
            )
        )
    )
