"""Where the simulator gets its per-rotor source SWL table (contracts.md, in-loop acoustics).

The real table is ``sim.acoustics.inloop.default_swl_table()``. Until that module
exists, a documented placeholder emission law stands in (issue 3), so that the
noise term has the right structure and magnitude:

    L(zeta, rpm) = 81.0 + 50 log10(max(rpm, 100) / 2500) - 20 sin^2(zeta)   [dB, one rotor]

i.e. a tip-speed 5th-power law around 81 dB per rotor at the 2500 RPM reference
(four rotors: about 87 dB, the paper's Table 7 baseline source SWL) radiating
20 dB more straight down than sideways (physics.md, Acoustics).
"""

from __future__ import annotations

from functools import cache

import numpy as np


@cache
def swl_arrays() -> tuple[np.ndarray, float, float, str]:
    """``(level_db[n_zeta, n_rpm], zeta_step [rad], rpm_step [RPM], source)`` on grids from 0."""
    try:
        from sim.acoustics.inloop import default_swl_table
    except ImportError:
        return _placeholder()
    tab = default_swl_table()
    level = np.ascontiguousarray(tab.level_db, dtype=np.float64)
    return level, float(tab.zeta[1] - tab.zeta[0]), float(tab.rpm[1] - tab.rpm[0]), "acoustics.inloop"


def _placeholder() -> tuple[np.ndarray, float, float, str]:
    zeta = np.linspace(0.0, np.pi, 37)
    rpm = np.linspace(0.0, 3000.0, 301)
    by_rpm = 81.0 + 50.0 * np.log10(np.maximum(rpm, 100.0) / 2500.0)
    level = by_rpm[None, :] - 20.0 * np.sin(zeta)[:, None] ** 2
    return np.ascontiguousarray(level), float(zeta[1]), float(rpm[1]), "placeholder"
