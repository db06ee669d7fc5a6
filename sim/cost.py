"""Cost of one flight (paper Eq. 17, Table 3): every term apart, and the weight calibration.

Raw terms (unweighted), all independent of the sampling rate:
    mission_time          T_f [s] (the horizon if the mission is not completed)
    final_distance        ||p_f - p*||^gamma_d [m^gamma_d]
    attitude_oscillation  sum_k |d roll| + |d pitch| = integral of |roll'| + |pitch'| dt [rad]
    thrust_oscillation    sum_k |d T_cmd| = integral of |T_cmd'| dt [N]
    completion            P_c x fraction of waypoints missed
    overshoot             sum_j max excess past waypoint j along its approach [m]
    power                 integral of P dt [J]
    noise                 integral of SWL^p dt + max(SWL)   (SWL in dB, p = 12)
    no_movement           P_nm if the vehicle never moved (or the gains were invalid)

Weights: ``python -m sim.cost calibrate`` flies the manual baseline on the
training mission without turbulence and sets each weight so that the
baseline's term takes the paper's magnitude (physics.md, Cost); the result
ships in ``sim/assets/cost_weights.json`` and is the default of ``CostWeights``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path

import numpy as np

from hushtune.names import TERM_NAMES
from sim._layout import (
    T_COMPLETION,
    T_FINAL_DISTANCE,
    T_NO_MOVEMENT,
)
from sim.params import CostWeights

#: Contributions the manual baseline gets after calibration (paper's configuration, physics.md).
#: mission_time, final_distance and completion keep weight 1 (time ~80 s is the paper's value as
#: is); thrust oscillation is not in Eq. 17's listed magnitudes and gets a small share so that a
#: chattering thrust command (e.g. Kd_vsp / m > 1) stays visible.
CALIBRATION_TARGETS = {
    "attitude_oscillation": 57.0,
    "overshoot": 52.0,
    "power": 14.0,
    "noise": 13.0,
    "thrust_oscillation": 1.0,
}
WEIGHTS_FILE = Path(__file__).resolve().parent / "assets" / "cost_weights.json"
#: Replaces a non-finite raw term so that a cost is always finite.
NONFINITE_PENALTY = 1e12


def shape_raw(kernel_raw: np.ndarray, w: CostWeights) -> np.ndarray:
    """Turn the kernel's raw accumulators [9] into the raw terms of Table 3 (still unweighted)."""
    raw = np.array(kernel_raw, dtype=np.float64, copy=True)
    raw[T_FINAL_DISTANCE] = raw[T_FINAL_DISTANCE] ** w.gamma_d
    raw[T_COMPLETION] = raw[T_COMPLETION] * w.completion_penalty
    raw[T_NO_MOVEMENT] = raw[T_NO_MOVEMENT] * w.no_movement_penalty
    raw[~np.isfinite(raw)] = NONFINITE_PENALTY
    return raw


def weight_vector(w: CostWeights) -> np.ndarray:
    """The weights in ``TERM_NAMES`` order."""
    return np.array([getattr(w, n) for n in TERM_NAMES], dtype=np.float64)


def combine(raw: np.ndarray, w: CostWeights) -> tuple[float, dict[str, float], dict[str, float]]:
    """Weighted terms and total (Eq. 17).

    Returns:
        ``(cost, terms, raw)``: terms are weighted contributions summing to cost.
    """
    contrib = raw * weight_vector(w)
    contrib[~np.isfinite(contrib)] = NONFINITE_PENALTY
    terms = {n: float(v) for n, v in zip(TERM_NAMES, contrib, strict=True)}
    raw_d = {n: float(v) for n, v in zip(TERM_NAMES, raw, strict=True)}
    return float(math.fsum(terms.values())), terms, raw_d


def calibrate(gains: str | np.ndarray = "manual", rotor_model: str | None = None) -> dict:
    """Fly the baseline on ``training_composite`` (no turbulence) and derive the weights.

    Args:
        gains: the baseline: a named set (``sim.gains.named_gains``) or a 15-vector, e.g. the
            automated Ziegler-Nichols gains.
        rotor_model: rotor table kind; default the scenario's.

    Returns:
        A JSON-able dict: ``weights``, ``targets``, the baseline's ``raw`` terms and metrics.
    """
    from sim.engine import evaluate
    from sim.gains import named_gains
    from sim.params import Scenario

    unit = CostWeights(mission_time=1.0, final_distance=1.0, attitude_oscillation=1.0, thrust_oscillation=1.0,
                       completion=1.0, overshoot=1.0, power=1.0, noise=1.0)
    scen = dataclasses.replace(Scenario.default("training_composite", turbulence=False), cost_weights=unit)
    if rotor_model is not None:
        scen = scen.replace(rotor_model=rotor_model)
    vector = named_gains(gains) if isinstance(gains, str) else np.asarray(gains, dtype=np.float64)
    ev = evaluate(vector[None, :], scen, np.array([0]))[0]
    weights = {n: 1.0 for n in TERM_NAMES}
    for name, target in CALIBRATION_TARGETS.items():
        value = ev.raw[name]
        if not value > 0:
            raise RuntimeError(f"calibration: baseline term {name} is {value}; cannot scale it")
        weights[name] = target / value
    return {
        "about": "Cost weights calibrated on the manual baseline, training_composite, no turbulence "
                 "(python -m sim.cost calibrate). Targets are the paper's magnitudes (physics.md, Cost).",
        "baseline_gains": gains if isinstance(gains, str) else [float(v) for v in vector],
        "rotor_model": scen.rotor_model,
        "targets": CALIBRATION_TARGETS,
        "weights": weights,
        "baseline_raw": ev.raw,
        "baseline_metrics": ev.metrics,
        "baseline_abort_reason": ev.abort_reason,
    }


def main(argv: list[str] | None = None) -> int:
    """``python -m sim.cost calibrate [--write | --check]``."""
    parser = argparse.ArgumentParser(prog="python -m sim.cost")
    sub = parser.add_subparsers(dest="cmd", required=True)
    cal = sub.add_parser("calibrate", help="calibrate the weights on the manual baseline")
    cal.add_argument("--check", action="store_true", help="only compare with the shipped weights")
    cal.add_argument("--output", type=Path, default=WEIGHTS_FILE)
    cal.add_argument("--rotor-model", default=None, help="rotor table kind (default: the scenario's)")
    cal.add_argument("--gains", default="manual",
                     help="baseline: a named set or a JSON file with a list of 15 gains")
    args = parser.parse_args(argv)
    gains: str | np.ndarray = args.gains
    if Path(args.gains).is_file():
        gains = np.array(json.loads(Path(args.gains).read_text()), dtype=np.float64)
    result = calibrate(gains, rotor_model=args.rotor_model)
    if args.check:
        shipped = json.loads(WEIGHTS_FILE.read_text())["weights"]
        ok = all(math.isclose(shipped[n], result["weights"][n], rel_tol=1e-9) for n in TERM_NAMES)
        print("shipped weights match" if ok else "shipped weights DIFFER from a fresh calibration")
        return 0 if ok else 1
    args.output.write_text(json.dumps(result, indent=1, sort_keys=True) + "\n")
    for n in TERM_NAMES:
        print(f"{n:22s} raw {result['baseline_raw'][n]:14.6g}  weight {result['weights'][n]:.6g}")
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
