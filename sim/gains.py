"""The 15 optimized PID gains: names, named sets and the paper's search boxes.

Order (paper Section 2.2, ``gains_and_bounds.json``): pos, alt, att, hsp, vsp,
each ``(Kp, Ki, Kd)``. The yaw loop is fixed (``YAW_GAINS``) and not optimized.
"""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from hushtune.names import GAIN_LOOPS, GAIN_NAMES, N_GAINS

LOOPS = GAIN_LOOPS

#: Named sets and the JSON key they come from.
_NAMED_KEYS = {
    "manual": "manual_ziegler_nichols",
    "manual-damped": "manual_damped",
    "companion-gwo": "companion_gwo_turbulence_optimum",
}
GAIN_SET_NAMES = tuple(_NAMED_KEYS)


@cache
def _data() -> dict[str, Any]:
    return json.loads((Path(__file__).resolve().parent / "assets" / "gains_and_bounds.json").read_text())


def _vector(entry: dict[str, Any]) -> np.ndarray:
    return np.array([float(v) for loop in LOOPS for v in entry[loop]], dtype=np.float64)


def named_gains(name: str) -> np.ndarray:
    """Return a named gain set as a float64 vector of length 15.

    Args:
        name: ``manual`` (the paper's Ziegler-Nichols baseline), ``manual-damped``
            (Kd_att = 0.2, a quiet hover) or ``companion-gwo``.

    Raises:
        ValueError: for an unknown name.
    """
    if name not in _NAMED_KEYS:
        raise ValueError(f"gains: unknown set {name!r}; use one of {', '.join(GAIN_SET_NAMES)}")
    return _vector(_data()[_NAMED_KEYS[name]])


def realistic_reference() -> np.ndarray:
    """The manual gains rescaled by hand for the realistic physics preset (docs/physics-realistic.md).

    The paper's attitude gains (Kp 20, Kd 0.01) diverge at the realistic inertia with motor lag;
    this set uses Kp_att 5, Ki_att 0.1, Kd_att 1 (damping ratio about 0.8 at I_x = 0.104 kg m^2)
    and Kp_hsp 0.3, which keeps the velocity loop (about 9.81 Kp_hsp rad/s) well inside the
    attitude loop (about 7 rad/s); with Kp_hsp 1 the cascade limit-cycles in wind. Not a tuned
    optimum: a reference that flies, for tests and benchmarks.
    """
    g = named_gains("manual")
    g[6:9] = (5.0, 0.1, 1.0)
    g[9] = 0.3
    return g


def yaw_gains() -> tuple[float, float, float]:
    """The fixed yaw set (Kp, Ki, Kd) = (0.5, 1e-6, 0.1) of the paper's configuration."""
    kp, ki, kd = _data()["manual_ziegler_nichols"]["yaw"]
    return float(kp), float(ki), float(kd)


def bounded_box() -> tuple[np.ndarray, np.ndarray]:
    """The paper's bounded search box (test cases 2 and 3) as ``(lower, upper)`` [15] arrays."""
    box = _data()["bounded_search_box"]
    lo = np.array([float(box[n][0]) for n in GAIN_NAMES])
    hi = np.array([float(box[n][1]) for n in GAIN_NAMES])
    return lo, hi


def wide_box() -> tuple[np.ndarray, np.ndarray]:
    """The paper's wide box (test case 1): every gain in [0, 1e5]."""
    lo, hi = _data()["wide_search_box"]["all_gains"]
    return np.full(N_GAINS, float(lo)), np.full(N_GAINS, float(hi))


def gains_to_dict(gains: np.ndarray) -> dict[str, float]:
    """Map a 15-vector to ``{name: value}``."""
    g = np.asarray(gains, dtype=np.float64).reshape(-1)
    if g.size != N_GAINS:
        raise ValueError(f"gains must have {N_GAINS} values, got {g.size}")
    return {n: float(v) for n, v in zip(GAIN_NAMES, g, strict=True)}
