"""Soft actor-critic as a one-step optimizer (paper Section 2.7, Eq. 30-32).

Twin critics regress the normalized reward; the tanh-Gaussian actor maximizes
``min_j Q_j - alpha log pi``; the temperature ``alpha`` is adapted to the target
entropy ``-d`` (Haarnoja et al. 2018, automatic entropy tuning). Bookkeeping in
`services.optimizers._actor_critic`, networks in `services.optimizers._rl`.
"""

from __future__ import annotations

from typing import Any, ClassVar

from services.optimizers._actor_critic import COMMON_RL_DEFAULTS, ActorCriticOptimizer
from services.optimizers._base import _check_number


class SoftActorCritic(ActorCriticOptimizer):
    """SAC over the unit box."""

    algorithm = "sac"
    learner_name = "SacLearner"
    DEFAULTS: ClassVar[dict[str, Any]] = {
        **COMMON_RL_DEFAULTS, "alpha_lr": 1e-3, "target_entropy": None, "init_alpha": 0.05}

    @classmethod
    def check_settings(cls, s: dict[str, Any]) -> None:
        super().check_settings(s)
        _check_number("alpha_lr", s["alpha_lr"], lo=0.0, hi=1.0, lo_open=True)
        _check_number("init_alpha", s["init_alpha"], lo=0.0, hi=1e3, lo_open=True)
        if s["target_entropy"] is not None:
            _check_number("target_entropy", s["target_entropy"], lo=-1e3, hi=1e3)
