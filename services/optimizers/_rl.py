"""Actor-critic learners for the one-step (horizon 1) PID-tuning MDP (paper Section 2.7).

Imported only by `services.optimizers.sac` / `.td3` on first use (torch is heavy).

With horizon 1 the Bellman target collapses to the reward (Eq. 30, 33), so the
twin critics are regressors of the (normalized) reward over actions, and the
actor is a learned proposal distribution (SAC) or point (TD3). The observation
is a fixed nominal context ``s`` (a vector of zeros, paper: "fixed to a nominal
initialization"), so there is no transition and no target network is needed for
bootstrapping. Actions live in ``[-1, 1]^d`` (tanh squashing); the optimizer
maps them to the unit box as ``u = (a + 1) / 2``.

Notation: ``d`` action dimension, ``B`` batch size; tensors are float32.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch
from torch import nn

from services.optimizers._codec import decode_array, encode_array

LOG_STD_MIN, LOG_STD_MAX = -5.0, 1.0


def mlp(n_in: int, n_out: int, hidden: int, layers: int) -> nn.Sequential:
    """A ReLU multilayer perceptron with ``layers`` hidden layers of ``hidden`` units."""
    mods: list[nn.Module] = []
    width = n_in
    for _ in range(layers):
        mods += [nn.Linear(width, hidden), nn.ReLU()]
        width = hidden
    mods.append(nn.Linear(width, n_out))
    return nn.Sequential(*mods)


class TwinCritic(nn.Module):
    """Two independent critics Q_j(s, a) (Eq. 31, 34)."""

    def __init__(self, d: int, hidden: int, layers: int) -> None:
        super().__init__()
        self.q1 = mlp(2 * d, 1, hidden, layers)
        self.q2 = mlp(2 * d, 1, hidden, layers)

    def forward(self, s: torch.Tensor, a: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        x = torch.cat([s, a], dim=1)
        return self.q1(x)[:, 0], self.q2(x)[:, 0]


def tensors_to_json(tensors: dict[str, torch.Tensor]) -> dict[str, Any]:
    return {k: encode_array(v.detach().cpu().numpy()) for k, v in tensors.items()}


def json_to_tensors(d: dict[str, Any]) -> dict[str, torch.Tensor]:
    return {k: torch.from_numpy(decode_array(v)) for k, v in d.items()}


def adam_to_json(opt: torch.optim.Optimizer) -> dict[str, Any]:
    """Adam moments and step counts (param_groups are rebuilt from the settings)."""
    sd = opt.state_dict()["state"]
    return {str(i): tensors_to_json(st) for i, st in sd.items()}


def adam_from_json(opt: torch.optim.Optimizer, d: dict[str, Any]) -> None:
    sd = opt.state_dict()
    sd["state"] = {int(i): json_to_tensors(st) for i, st in d.items()}
    opt.load_state_dict(sd)


class Learner:
    """Common parts: networks built under a fixed seed, a torch Generator, JSON state."""

    def __init__(self, d: int, settings: dict[str, Any], seed: int) -> None:
        torch.set_num_threads(1)  # small networks: threads only add contention (and nondeterminism)
        self.d = d
        self.s = settings
        self.gen = torch.Generator().manual_seed(seed)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            self._build()
        self.obs = torch.zeros(1, d)

    def _build(self) -> None:
        raise NotImplementedError

    def modules(self) -> dict[str, nn.Module]:
        raise NotImplementedError

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        raise NotImplementedError

    def extra_tensors(self) -> dict[str, torch.Tensor]:
        return {}

    def state(self) -> dict[str, Any]:
        return {
            "modules": {k: tensors_to_json(m.state_dict()) for k, m in self.modules().items()},
            "optim": {k: adam_to_json(o) for k, o in self.optimizers().items()},
            "extra": tensors_to_json(self.extra_tensors()),
            "gen": encode_array(self.gen.get_state().numpy()),
            "n_updates": self.n_updates,
        }

    def load(self, d: dict[str, Any]) -> None:
        for k, m in self.modules().items():
            m.load_state_dict(json_to_tensors(d["modules"][k]))
        for k, t in json_to_tensors(d["extra"]).items():
            with torch.no_grad():
                self.extra_tensors()[k].copy_(t)
        for k, o in self.optimizers().items():
            adam_from_json(o, d["optim"][k])
        self.gen.set_state(torch.from_numpy(decode_array(d["gen"])))
        self.n_updates = int(d["n_updates"])

    def _obs(self, n: int) -> torch.Tensor:
        return self.obs.expand(n, self.d)


class SacLearner(Learner):
    """SAC (Haarnoja et al. 2018) in the one-step form: Eq. 30-32, automatic temperature."""

    def _build(self) -> None:
        s, d = self.s, self.d
        self.actor = mlp(d, 2 * d, s["hidden"], s["layers"])
        self.critic = TwinCritic(d, s["hidden"], s["layers"])
        self.log_alpha = torch.full((1,), math.log(s["init_alpha"]), requires_grad=True)
        self.opt_actor = torch.optim.Adam(self.actor.parameters(), lr=s["actor_lr"])
        self.opt_critic = torch.optim.Adam(self.critic.parameters(), lr=s["critic_lr"])
        self.opt_alpha = torch.optim.Adam([self.log_alpha], lr=s["alpha_lr"])
        self.target_entropy = -float(d) if s["target_entropy"] is None else float(s["target_entropy"])
        self.n_updates = 0

    def modules(self) -> dict[str, nn.Module]:
        return {"actor": self.actor, "critic": self.critic}

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {"actor": self.opt_actor, "critic": self.opt_critic, "alpha": self.opt_alpha}

    def extra_tensors(self) -> dict[str, torch.Tensor]:
        return {"log_alpha": self.log_alpha}

    def _sample(self, n: int) -> tuple[torch.Tensor, torch.Tensor]:
        """n actions in [-1, 1]^d and their log-densities (tanh change of variables)."""
        out = self.actor(self._obs(n))
        mean, log_std = out[:, : self.d], out[:, self.d:].clamp(LOG_STD_MIN, LOG_STD_MAX)
        std = log_std.exp()
        eps = torch.randn(mean.shape, generator=self.gen)
        pre = mean + std * eps
        a = torch.tanh(pre)
        logp = (-0.5 * eps.pow(2) - log_std - 0.5 * math.log(2 * math.pi)).sum(1)
        logp = logp - (2.0 * (math.log(2.0) - pre - nn.functional.softplus(-2.0 * pre))).sum(1)
        return a, logp

    def act(self, n: int) -> np.ndarray:
        with torch.no_grad():
            a, _ = self._sample(n)
        return a.numpy().astype(np.float64)

    def update(self, a: torch.Tensor, r: torch.Tensor) -> None:
        """One gradient step of critics, actor and temperature on a replay batch."""
        q1, q2 = self.critic(self._obs(a.shape[0]), a)
        critic_loss = (q1 - r).pow(2).mean() + (q2 - r).pow(2).mean()  # Eq. 31, target y = r (Eq. 30)
        self.opt_critic.zero_grad()
        critic_loss.backward()
        self.opt_critic.step()
        alpha = self.log_alpha.exp().detach()
        a_new, logp = self._sample(a.shape[0])
        q1n, q2n = self.critic(self._obs(a.shape[0]), a_new)
        actor_loss = (alpha * logp - torch.min(q1n, q2n)).mean()  # Eq. 32
        self.opt_actor.zero_grad()
        actor_loss.backward()
        self.opt_actor.step()
        alpha_loss = -(self.log_alpha * (logp.detach() + self.target_entropy)).mean()
        self.opt_alpha.zero_grad()
        alpha_loss.backward()
        self.opt_alpha.step()
        self.n_updates += 1


class Td3Learner(Learner):
    """TD3 (Fujimoto et al. 2018) in the one-step form: Eq. 33-34, delayed actor updates.

    Target policy smoothing has no next action to smooth when H = 1; as in Eq. 33 the
    critics regress the reward at the stored action plus clipped Gaussian noise,
    which smooths the value estimate around evaluated points in the same way.
    """

    def _build(self) -> None:
        s, d = self.s, self.d
        self.actor = mlp(d, d, s["hidden"], s["layers"])
        self.critic = TwinCritic(d, s["hidden"], s["layers"])
        self.opt_actor = torch.optim.Adam(self.actor.parameters(), lr=s["actor_lr"])
        self.opt_critic = torch.optim.Adam(self.critic.parameters(), lr=s["critic_lr"])
        self.n_updates = 0

    def modules(self) -> dict[str, nn.Module]:
        return {"actor": self.actor, "critic": self.critic}

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {"actor": self.opt_actor, "critic": self.opt_critic}

    def act(self, n: int) -> np.ndarray:
        """Deterministic action plus exploration noise, clipped to [-1, 1]."""
        with torch.no_grad():
            mu = torch.tanh(self.actor(self._obs(n)))
            noise = self.s["exploration_noise"] * torch.randn(mu.shape, generator=self.gen)
            return (mu + noise).clamp(-1.0, 1.0).numpy().astype(np.float64)

    def update(self, a: torch.Tensor, r: torch.Tensor) -> None:
        s = self.s
        smooth = (s["target_noise"] * torch.randn(a.shape, generator=self.gen)).clamp(
            -s["noise_clip"], s["noise_clip"])
        a_s = (a + smooth).clamp(-1.0, 1.0)
        q1, q2 = self.critic(self._obs(a.shape[0]), a_s)
        critic_loss = (q1 - r).pow(2).mean() + (q2 - r).pow(2).mean()  # Eq. 34, y = r (Eq. 33)
        self.opt_critic.zero_grad()
        critic_loss.backward()
        self.opt_critic.step()
        self.n_updates += 1
        if self.n_updates % s["policy_delay"] == 0:
            mu = torch.tanh(self.actor(self._obs(1)))
            actor_loss = -self.critic(self._obs(1), mu)[0].mean()  # deterministic policy gradient
            self.opt_actor.zero_grad()
            actor_loss.backward()
            self.opt_actor.step()
