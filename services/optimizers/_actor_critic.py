"""Shared ask/tell shell of SAC and TD3: warm start, random start-up, replay, rewards.

The one-step formulation of paper Section 2.7: each candidate is an action,
its reward is ``-J`` and the episode ends. This class owns the bookkeeping;
the networks and update rules live in `services.optimizers._rl` (torch,
imported on first use so that ``import services.optimizers`` stays torch-free).

- The first action is the warm start (when given), then ``start_steps`` uniform
  random actions, then actions sampled from the policy.
- Replay buffer: every told action (float32, in ``[-1, 1]^d``) with its cost, up to
  ``buffer_size`` (oldest dropped).
- Reward normalization: ``r = -standardize(clip(J))`` over the whole buffer,
  recomputed at each `tell` (costs clipped at median + 5 IQR so that penalty or inf
  costs mark bad actions without squashing the rest; see
  `services.optimizers._base.robust_standardize`). Raw ``-J`` spans orders of
  magnitude and would make the critics' learning rate meaningless.
- Updates: ``updates_per_sample`` gradient steps per told action, each on
  ``batch_size`` transitions drawn uniformly (with replacement) from the buffer.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from services.optimizers._base import Optimizer, _check_number, robust_standardize
from services.optimizers._codec import decode_array, encode_array

RL_CAPS: dict[str, int] = {
    "hidden": 1024, "layers": 8, "batch_size": 4096, "buffer_size": 1_000_000, "start_steps": 1_000_000,
    "updates_per_sample": 100,
}
"""Caps of the size settings: networks of at most 8 x 1024 units, bounded replay and update work."""

COMMON_RL_DEFAULTS: dict[str, Any] = {
    "hidden": 64, "layers": 2, "batch_size": 128, "start_steps": 30, "updates_per_sample": 1,
    "buffer_size": 100_000, "actor_lr": 1e-3, "critic_lr": 1e-3,
}


class ActorCriticOptimizer(Optimizer):
    """Base of `SoftActorCritic` and `TwinDelayedDDPG`; subclasses set ``learner_name``."""

    learner_name = ""

    @classmethod
    def check_settings(cls, s: dict[str, Any]) -> None:
        for key in ("hidden", "layers", "batch_size", "buffer_size"):
            _check_number(key, s[key], lo=1, hi=RL_CAPS[key], integer=True)
            s[key] = int(s[key])
        for key in ("start_steps", "updates_per_sample"):
            _check_number(key, s[key], lo=0, hi=RL_CAPS[key], integer=True)
            s[key] = int(s[key])
        for key in ("actor_lr", "critic_lr"):
            _check_number(key, s[key], lo=0.0, hi=1.0, lo_open=True)

    def _make_learner(self, seed: int) -> Any:
        from services.optimizers import _rl

        return getattr(_rl, self.learner_name)(self.dim, self.settings, seed)

    def _init(self) -> None:
        self.learner = self._make_learner(int(self.rng.integers(0, 2**62)))
        self.buf_a = np.zeros((0, self.dim), np.float32)
        self.buf_c = np.zeros(0)
        self.n_random = 0  # uniform start-up actions handed out so far

    def _ask(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        U = np.empty((n, self.dim))
        i = 0
        warm = self._consume_warm()
        if warm is not None:
            U[0] = warm
            i = 1
        n_random = max(0, min(n - i, self.settings["start_steps"] - self.n_random))
        self.n_random += n_random
        U[i:i + n_random] = self.rng.random((n_random, self.dim))
        i += n_random
        if i < n:
            U[i:] = (self.learner.act(n - i) + 1.0) / 2.0
        return U, np.zeros((n, 2), np.int64)

    def _tell(self, U: np.ndarray, tags: np.ndarray, costs: np.ndarray) -> None:
        import torch

        a = (2.0 * U - 1.0).astype(np.float32)
        self.buf_a = np.concatenate([self.buf_a, a])[-self.settings["buffer_size"]:]
        self.buf_c = np.concatenate([self.buf_c, costs])[-self.settings["buffer_size"]:]
        r = torch.from_numpy((-robust_standardize(self.buf_c)).astype(np.float32))
        A = torch.from_numpy(self.buf_a)
        s = self.settings
        for _ in range(len(costs) * s["updates_per_sample"]):
            idx = torch.from_numpy(self.rng.integers(0, len(self.buf_c), s["batch_size"]))
            self.learner.update(A[idx], r[idx])

    def _state(self) -> dict[str, Any]:
        return {"learner": self.learner.state(), "buf_a": encode_array(self.buf_a),
                "buf_c": encode_array(self.buf_c), "n_random": self.n_random}

    def _load(self, d: dict[str, Any]) -> None:
        self.learner = self._make_learner(0)
        self.learner.load(d["learner"])
        self.buf_a = decode_array(d["buf_a"]).reshape(-1, self.dim)
        self.buf_c = decode_array(d["buf_c"])
        self.n_random = int(d["n_random"])
