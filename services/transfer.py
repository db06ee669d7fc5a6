"""How far gains transfer between the physics presets (issue 12): a panel flown under both.

Each gain set of a panel flies both presets on the given missions and turbulence seeds; its cost
under a preset is the mean over missions and seeds. The report gives, per preset, each set's
cost and rank, the Spearman rank correlation of the two columns, and, when the panel names the
best of a tuning run under each preset, the regrets of flying one preset's best under the other:

    regret_paper_to_realistic = J_realistic(best_paper) - J_realistic(best_realistic)
    regret_realistic_to_paper = J_paper(best_realistic) - J_paper(best_paper)

(cost points; positive means the other preset's gains are worse where they are flown). The flight
conditions are the same under both presets (moderate MIL-F-8785C turbulence by default); the
realistic preset adds its steady mean wind, which the paper's model cannot have.

Pure given its inputs: ``sim.engine.evaluate`` in this process, no database.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

PRESETS = ("paper", "realistic")
BEST_PAPER = "best-paper"
BEST_REALISTIC = "best-realistic"


@dataclass(frozen=True)
class Conditions:
    """Where the panel flies.

    Attributes:
        missions: packaged mission names.
        seeds: turbulence seeds (each mission flies each seed).
        w20_knots: turbulence W20 [kt] (30: MIL-F-8785C moderate); 0 turns turbulence off.
        wind_speed_6m_m_s, wind_from_deg: the realistic preset's mean wind [m/s], [deg].
    """

    missions: tuple[str, ...] = ("training_composite", "unseen_test")
    seeds: tuple[int, ...] = tuple(range(4))
    w20_knots: float = 30.0
    wind_speed_6m_m_s: float = 5.0
    wind_from_deg: float = 270.0


def scenario(preset: str, mission: str, cond: Conditions) -> Any:
    """The ``sim.params.Scenario`` of one preset and mission under ``cond``."""
    from sim.params import PhysicsSettings, Scenario, TurbulenceSettings

    sc = Scenario.default(mission)
    turb = TurbulenceSettings(enabled=cond.w20_knots > 0, w20_knots=cond.w20_knots or 15.0)
    physics = PhysicsSettings(preset="paper")
    if preset == "realistic":
        physics = PhysicsSettings.preset_named("realistic", wind_speed_6m_m_s=cond.wind_speed_6m_m_s,
                                               wind_from_deg=cond.wind_from_deg)
    return dataclasses.replace(sc, turbulence=turb, physics=physics)


def mean_costs(gains: np.ndarray, preset: str, cond: Conditions) -> np.ndarray:
    """Mean cost [n] of each row of ``gains`` [n, 15] over ``cond``'s missions and seeds."""
    from sim.engine import evaluate

    g = np.atleast_2d(np.asarray(gains, dtype=np.float64))
    total = np.zeros(g.shape[0])
    for mission in cond.missions:
        sc = scenario(preset, mission, cond)
        rows = np.repeat(g, len(cond.seeds), axis=0)
        seeds = np.tile(np.asarray(cond.seeds, dtype=np.int64), g.shape[0])
        costs = np.array([e.cost for e in evaluate(rows, sc, seeds)]).reshape(g.shape[0], len(cond.seeds))
        total += costs.mean(axis=1)
    return total / len(cond.missions)


def spearman(a: Sequence[float] | np.ndarray, b: Sequence[float] | np.ndarray) -> float:
    """Spearman's rank correlation of two equally long samples (average ranks for ties)."""
    from scipy.stats import spearmanr

    if len(a) != len(b) or len(a) < 2:
        raise ValueError("spearman needs two samples of the same length >= 2")
    return float(spearmanr(a, b).statistic)


def tune(preset: str, evaluations: int, seed: int, mission: str = "training_composite",
         cond: Conditions | None = None, algorithm: str = "gwo") -> tuple[np.ndarray, float]:
    """A short tuning run under ``preset`` (training mission, one common turbulence seed).

    The paper's bounded box and manual warm start, as a default study; ``evaluations`` in
    generations of the algorithm's population. Returns (best gains [15], its training cost).
    """
    from services.optimizers import make_optimizer
    from sim.gains import named_gains

    cond = cond or Conditions()
    train = dataclasses.replace(cond, missions=(mission,), seeds=(seed,))
    opt = make_optimizer({"algorithm": algorithm, "settings": {"planned_evaluations": evaluations}}, 15,
                         "bounded", seed, warm_start=named_gains("manual"))
    pop = int(opt.settings.get("population", 30))
    best_x, best_c = named_gains("manual"), float("inf")
    done = 0
    while done < evaluations:
        x = opt.ask(min(pop, evaluations - done))
        c = mean_costs(x, preset, train)
        opt.tell(x, c)
        done += len(c)
        i = int(np.argmin(c))
        if c[i] < best_c:
            best_x, best_c = x[i].copy(), float(c[i])
    return best_x, best_c


def report(panel: Mapping[str, np.ndarray], cond: Conditions) -> dict[str, Any]:
    """Fly ``panel`` (name -> gains [15]) under both presets; costs, ranks, Spearman and regrets.

    Regrets are reported when the panel holds ``best-paper`` and ``best-realistic``.
    """
    names = list(panel)
    gains = np.stack([np.asarray(panel[n], dtype=np.float64) for n in names])
    costs = {p: mean_costs(gains, p, cond) for p in PRESETS}
    out: dict[str, Any] = {
        "conditions": dataclasses.asdict(cond),
        "panel": {n: {"gains": [float(v) for v in gains[i]],
                      **{f"cost_{p}": float(costs[p][i]) for p in PRESETS},
                      **{f"rank_{p}": int(np.argsort(np.argsort(costs[p]))[i]) + 1 for p in PRESETS}}
                  for i, n in enumerate(names)},
        "spearman_rank": spearman(costs["paper"], costs["realistic"]) if len(names) >= 2 else None,
    }
    if BEST_PAPER in panel and BEST_REALISTIC in panel:
        ip, ir = names.index(BEST_PAPER), names.index(BEST_REALISTIC)
        out["regret_paper_to_realistic"] = float(costs["realistic"][ip] - costs["realistic"][ir])
        out["regret_realistic_to_paper"] = float(costs["paper"][ir] - costs["paper"][ip])
    return out
