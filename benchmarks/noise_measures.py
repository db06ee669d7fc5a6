"""Noise measures (issue 15, "Noise measures"): what the paper's term and the energetic one see.

- ``tilt``: one hover point (four rotors at 2500 RPM) seen at 0, 20 and 30 degrees of tilt: the
  paper's source SWL at the tilt angle (its noise term integrates that level) and the energetic
  measure's sphere-integrated sound power (``sim.params.NoiseObjective``).
- ``chatter``: the manual gains against the companion code's GWO gains (Kd_vsp / m > 1 makes the
  thrust command chatter) on ``unseen_test`` without turbulence: the change of the paper's raw
  noise term, of the energetic term (also in dB), of the arithmetic and the energetic mean SWL.
- ``cpu_ms_per_evaluation``: process CPU per evaluation (batch of 8, one numba thread) of the same
  scenario under each measure, interleaved over ``--repeats`` rounds (the kernel accumulates both
  measures always; the option only picks the term).

Writes ``benchmarks/results/noise_measures.json``.
Run: ``.venv/bin/python benchmarks/noise_measures.py [--repeats 5]``
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from pathlib import Path

import numba as nb
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]
sys.path.insert(0, str(ROOT))

from sim import _kernel  # noqa: E402
from sim.engine import _pack, evaluate  # noqa: E402
from sim.gains import named_gains  # noqa: E402
from sim.missions import load_mission  # noqa: E402
from sim.params import NoiseObjective, Scenario, TurbulenceSettings  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results" / "noise_measures.json"


def _scenario(measure: str, turbulence: bool = False) -> Scenario:
    return Scenario(
        mission=load_mission("unseen_test"),
        turbulence=TurbulenceSettings(enabled=turbulence),
        noise_objective=NoiseObjective(measure=measure),
    )


def tilt() -> dict[str, dict[str, float]]:
    sa = _pack(_scenario("energetic"))
    rpm = np.full(4, 2500.0)
    out = {}
    for deg in (0.0, 20.0, 30.0):
        pw, zeta = _kernel._source_power(rpm, math.cos(math.radians(deg)), sa)
        sphere = _kernel._sphere_power(pw, zeta, sa)
        out[f"{deg:g}_deg"] = {
            "paper_swl_db": 10.0 * math.log10(pw),
            "paper_p_norm_integrand": (10.0 * math.log10(pw)) ** 12,
            "sphere_power_w": sphere * 1e-12,
        }
    return out


def chatter() -> dict[str, float]:
    paper, energetic = _scenario("p_norm"), _scenario("energetic")
    g = np.stack([named_gains("manual"), named_gains("companion-gwo")])
    p = evaluate(g, paper, [0, 0])
    e = evaluate(g, energetic, [0, 0])
    calm, loud = e
    return {
        "paper_raw_noise_ratio": p[1].raw["noise"] / p[0].raw["noise"],
        "energetic_term_ratio": loud.raw["noise"] / calm.raw["noise"],
        "energetic_term_change_db": 10.0 * math.log10(loud.raw["noise"] / calm.raw["noise"]),
        "mission_time_ratio": loud.metrics["mission_time_s"] / calm.metrics["mission_time_s"],
        "arithmetic_mean_swl_change_db": loud.metrics["mean_swl_db"] - calm.metrics["mean_swl_db"],
        "energetic_mean_swl_change_db": loud.indicators["mean_swl_energetic_db"]
        - calm.indicators["mean_swl_energetic_db"],
        "manual_mean_swl_db": calm.metrics["mean_swl_db"],
        "manual_mean_swl_energetic_db": calm.indicators["mean_swl_energetic_db"],
        "manual_sound_energy_j": calm.indicators["source_sound_energy_j"],
    }


def cpu_ms(repeats: int) -> dict[str, float]:
    nb.set_num_threads(1)
    g = np.repeat(named_gains("manual")[None], 8, axis=0)
    seeds = np.arange(8)
    scen = {m: _scenario(m, turbulence=True) for m in ("p_norm", "energetic")}
    for s in scen.values():
        evaluate(g, s, seeds)  # compile and pack once
    times: dict[str, list[float]] = {m: [] for m in scen}
    for _ in range(repeats):
        for m, s in scen.items():
            t = time.process_time()
            evaluate(g, s, seeds)
            times[m].append((time.process_time() - t) * 1000.0 / len(g))
    return {m: statistics.median(v) for m, v in times.items()}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    res = {"tilt": tilt(), "chatter": chatter(), "cpu_ms_per_evaluation": cpu_ms(args.repeats)}
    for deg, r in res["tilt"].items():
        print(f"tilt {deg:>7s}: paper SWL {r['paper_swl_db']:.2f} dB, sphere {r['sphere_power_w']:.6e} W")
    for k, v in res["chatter"].items():
        print(f"chatter {k:32s} {v:.4g}")
    for k, v in res["cpu_ms_per_evaluation"].items():
        print(f"cpu ms per evaluation ({k}) {v:.2f}")
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(res, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
