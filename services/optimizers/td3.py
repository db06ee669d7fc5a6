"""Twin delayed DDPG as a one-step optimizer (paper Section 2.7, Eq. 33-34).

A deterministic tanh actor proposes the action; candidates add Gaussian
exploration noise (``exploration_noise``, in action units of [-1, 1]); critics
regress the reward at the stored action with clipped smoothing noise
(``target_noise``, ``noise_clip``); the actor follows the deterministic policy
gradient of Q1 every ``policy_delay`` critic steps (Fujimoto et al. 2018).
"""

from __future__ import annotations

from typing import Any, ClassVar

from services.optimizers._actor_critic import COMMON_RL_DEFAULTS, ActorCriticOptimizer
from services.optimizers._base import _check_number


class TwinDelayedDDPG(ActorCriticOptimizer):
    """TD3 over the unit box."""

    algorithm = "td3"
    learner_name = "Td3Learner"
    DEFAULTS: ClassVar[dict[str, Any]] = {
        **COMMON_RL_DEFAULTS, "exploration_noise": 0.1, "target_noise": 0.05, "noise_clip": 0.1,
        "policy_delay": 2}

    @classmethod
    def check_settings(cls, s: dict[str, Any]) -> None:
        super().check_settings(s)
        for key in ("exploration_noise", "target_noise", "noise_clip"):
            _check_number(key, s[key], lo=0.0, hi=1.0)
        _check_number("policy_delay", s["policy_delay"], lo=1, hi=100, integer=True)
        s["policy_delay"] = int(s["policy_delay"])
