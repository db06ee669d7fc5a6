"""Rotor report for people and for `make demo`: hover RPM, hover thrust/power, surrogate error.

`python -m sim.rotor.report` prints it; `rotor_report()` returns it as a dict.
Vehicle numbers are physics.md's (paper Table E.8): m = 5.2 kg, g = 9.81 m/s^2,
four rotors.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Sequence

import numpy as np
from scipy.optimize import brentq

from sim.rotor.bemt import BemtRotor
from sim.rotor.metrics import smape
from sim.rotor.model import RotorModel
from sim.rotor.surrogate import SurrogateRotor

MASS_KG = 5.2
G = 9.81
N_ROTORS = 4
REPORT_RPM = (1000.0, 2000.0, 2500.0, 3000.0)


def hover_rpm(model: RotorModel, mass: float = MASS_KG, g: float = G, n_rotors: int = N_ROTORS) -> float:
    """RPM at which n_rotors * T(RPM, V_inf = 0) = m g.

    Raises:
        ValueError: if the weight cannot be carried below 4000 RPM, or for bad arguments.
    """
    if not (math.isfinite(mass) and mass > 0 and math.isfinite(g) and g > 0 and n_rotors >= 1):
        raise ValueError("mass, g, n_rotors: must be positive")
    need = mass * g / n_rotors

    def excess(rpm: float) -> float:
        return float(model.forces(rpm, 0.0)[0]) - need

    if excess(4000.0) <= 0:
        raise ValueError(f"mass: {mass} kg cannot hover below 4000 RPM")
    return float(brentq(excess, 1.0, 4000.0, xtol=1e-9))


def ideal_hover_power(thrust: float | np.ndarray, rho: float, disk_area: float) -> float | np.ndarray:
    """Momentum-theory induced power at hover, T^1.5 / sqrt(2 rho A) [W] (paper Eq. A.1 with V_inf = 0)."""
    return np.asarray(thrust) ** 1.5 / math.sqrt(2.0 * rho * disk_area)


def rotor_report(n_check: int = 200, seed: int = 12345) -> dict:
    """Hover figures of the default rotor from the surrogate and the BEMT, and the surrogate's error.

    Args:
        n_check: fresh random points (0-4000 RPM x 0-20 m/s) for the error check.
        seed: seed of those points.

    Returns:
        dict: hover_rpm (surrogate, bemt), per-RPM hover T [N], P [W] and figure of merit
        (BEMT), the surrogate's stored held-out metrics, and SMAPE [%] on the fresh points.
    """
    sur, bemt = SurrogateRotor(), BemtRotor()
    rpm = np.asarray(REPORT_RPM)
    ts, _, ps = sur.forces(rpm, 0.0)
    tb, _, pb = bemt.forces(rpm, 0.0)
    fm = ideal_hover_power(tb, bemt.geometry.rho, bemt.geometry.disk_area) / pb
    rng = np.random.default_rng(seed)
    r, v = rng.uniform(0, 4000, n_check), rng.uniform(0, 20, n_check)
    t_s, q_s, p_s = sur.forces(r, v)
    t_b, q_b, p_b = bemt.forces(r, v)
    val = sur.metadata.get("validation", {})
    return {
        "hover_rpm": {"surrogate": hover_rpm(sur), "bemt": hover_rpm(bemt)},
        "hover_weight_n": MASS_KG * G,
        "hover": [
            {
                "rpm": float(rpm[i]), "T_n_surrogate": float(ts[i]), "T_n_bemt": float(tb[i]),
                "P_w_surrogate": float(ps[i]), "P_w_bemt": float(pb[i]), "figure_of_merit_bemt": float(fm[i]),
            }
            for i in range(len(rpm))
        ],
        "surrogate": {
            "config": sur.metadata.get("config"), "hidden": sur.metadata.get("hidden"),
            "heldout_smape_pct": val.get("smape_pct"),
            "fresh_points_smape_pct": {"T": smape(t_b, t_s), "Q": smape(q_b, q_s), "P": smape(p_b, p_s)},
            "n_fresh_points": n_check,
        },
    }


def main(argv: Sequence[str] | None = None) -> int:
    """CLI: print the report (`--json` for machine-readable output)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    rep = rotor_report()
    if "--json" in argv:
        print(json.dumps(rep, indent=2))
        return 0
    h = rep["hover_rpm"]
    print(f"hushtune rotor report (m = {MASS_KG} kg, 4 rotors, weight {rep['hover_weight_n']:.2f} N)")
    print(f"hover RPM: surrogate {h['surrogate']:.1f}, BEMT {h['bemt']:.1f}")
    print(f"{'RPM':>6} {'T sur [N]':>10} {'T BEMT [N]':>11} {'P sur [W]':>10} {'P BEMT [W]':>11} {'FM':>5}")
    for row in rep["hover"]:
        print(f"{row['rpm']:6.0f} {row['T_n_surrogate']:10.3f} {row['T_n_bemt']:11.3f} "
              f"{row['P_w_surrogate']:10.2f} {row['P_w_bemt']:11.2f} {row['figure_of_merit_bemt']:5.2f}")
    s = rep["surrogate"]
    print(f"surrogate {s['hidden']} {s['config']['activation'] if s['config'] else ''}")
    if s["heldout_smape_pct"]:
        held = s["heldout_smape_pct"]
        print("  held-out 20 % SMAPE [%]: " + ", ".join(f"{k} {v:.3f}" for k, v in held.items()))
    print(f"  {s['n_fresh_points']} fresh random points SMAPE [%]: "
          + ", ".join(f"{k} {v:.3f}" for k, v in s["fresh_points_smape_pct"].items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
