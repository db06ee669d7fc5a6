"""Search algorithms with explicit, JSON-serializable state (ask / tell / state / restore).

Every optimizer works in the unit box; `Box` maps to gains. Algorithms:
``random, ga, pso, gwo, bo, cmaes, sac, td3`` and the multi-objective ``nsga2, smsemoa,
parego`` (see `ALGORITHMS`; their `tell` also takes an objective vector per row). Importing this
package does not import torch, optuna or any algorithm module.
"""

from services.optimizers._base import MAX_PLANNED_EVALUATIONS, MAX_POPULATION, Optimizer
from services.optimizers._registry import (
    ALGORITHMS,
    describe_algorithms,
    make_optimizer,
    optimizer_class,
    restore,
)
from services.optimizers.box import GAIN_NAMES, MANUAL_GAINS, Box, make_box, parse_bounds, preset_box

__all__ = [
    "ALGORITHMS",
    "GAIN_NAMES",
    "MANUAL_GAINS",
    "MAX_PLANNED_EVALUATIONS",
    "MAX_POPULATION",
    "Box",
    "Optimizer",
    "describe_algorithms",
    "make_box",
    "make_optimizer",
    "optimizer_class",
    "parse_bounds",
    "preset_box",
    "restore",
]
