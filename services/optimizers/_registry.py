"""Registry: algorithm names -> classes, `make_optimizer` and `restore`.

Algorithm modules are imported on first use, so ``import services.optimizers``
stays fast and torch-free (SAC/TD3 import torch inside their own modules).
"""

from __future__ import annotations

import importlib
from typing import Any

import numpy as np

from hushtune.names import ALGORITHMS
from services.optimizers._base import Optimizer
from services.optimizers.box import parse_bounds

_MODULES: dict[str, tuple[str, str]] = {
    "random": ("services.optimizers.random_search", "RandomSearch"),
    "ga": ("services.optimizers.ga", "GeneticAlgorithm"),
    "pso": ("services.optimizers.pso", "ParticleSwarm"),
    "gwo": ("services.optimizers.gwo", "GreyWolf"),
    "bo": ("services.optimizers.bo", "BayesianOptimization"),
    "cmaes": ("services.optimizers.cmaes_es", "CmaEs"),
    "sac": ("services.optimizers.sac", "SoftActorCritic"),
    "td3": ("services.optimizers.td3", "TwinDelayedDDPG"),
    "nsga2": ("services.optimizers.nsga2", "NSGA2"),
    "smsemoa": ("services.optimizers.smsemoa", "SMSEMOA"),
    "parego": ("services.optimizers.parego", "ParEGO"),
}


def optimizer_class(name: Any) -> type[Optimizer]:
    """The class of algorithm ``name``; raises ValueError naming ``spec.algorithm`` if unknown."""
    if not isinstance(name, str) or name not in _MODULES:
        raise ValueError(f"spec.algorithm: unknown algorithm {name!r}; choose one of {list(ALGORITHMS)}")
    module, cls = _MODULES[name]
    return getattr(importlib.import_module(module), cls)


def describe_algorithms() -> list[dict[str, Any]]:
    """Every algorithm as ``{"name", "summary", "population", "settings"}``, in `ALGORITHMS` order.

    ``summary`` is the first line of the module's docstring (what the method is, and where the
    paper states it), ``settings`` the defaults a study spec's ``settings`` override, and
    ``population`` whether it has a ``population`` setting (its batch size). No torch import:
    the RL algorithms load torch only when they build their networks.
    """
    out = []
    for name in ALGORITHMS:
        cls = optimizer_class(name)
        doc = (importlib.import_module(cls.__module__).__doc__ or cls.__doc__ or name).strip()
        settings = cls.resolve_settings({})
        settings.pop("planned_evaluations", None)  # filled from the budget
        out.append(
            {
                "name": name,
                "summary": doc.splitlines()[0].rstrip("."),
                "population": "population" in settings,
                "settings": settings,
            }
        )
    return out


def _split_spec(spec: Any) -> tuple[str, dict[str, Any]]:
    if not isinstance(spec, dict):
        raise TypeError(f"spec must be a dict {{'algorithm', 'settings'}}, got {type(spec).__name__}")
    unknown = set(spec) - {"algorithm", "settings", "mode"}
    if unknown:
        raise ValueError(f"spec: unknown field(s) {sorted(unknown)}")
    if "algorithm" not in spec:
        raise ValueError("spec.algorithm is required")
    settings = spec.get("settings") or {}
    if not isinstance(settings, dict):
        raise TypeError("spec.settings must be a dict")
    return spec["algorithm"], settings


def make_optimizer(spec: dict[str, Any], dim: int, bounds: Any, seed: int,
                   warm_start: Any = None) -> Optimizer:
    """Build a fresh optimizer.

    Args:
        spec: ``{"algorithm": name, "settings": {...}, "mode": ...}``; settings override the paper
            defaults and may include ``planned_evaluations``; ``mode`` is ``"generational"``
            (default) or ``"asynchronous"`` (``services.optimizers._base``).
        dim: number of coordinates (15 for the PID gains).
        bounds: a `Box`, ``"bounded"``/``"wide"``, ``(lower, upper)`` or a dict with
            ``lower``/``upper``/``log``/``knee`` (see `services.optimizers.box.parse_bounds`).
        seed: non-negative integer; the whole run is a function of it and the told costs.
        warm_start: optional float[dim]: the first candidate asked (clipped into the box,
            with a warning, when outside).

    Raises:
        ValueError/TypeError naming the bad field (``spec.algorithm``, ``settings.<key>``,
        ``bounds.lower`` ...).
    """
    name, settings = _split_spec(spec)
    cls = optimizer_class(name)
    if isinstance(dim, bool) or not isinstance(dim, (int, np.integer)) or dim < 1:
        raise ValueError(f"dim must be a positive integer, got {dim!r}")
    dim = int(dim)
    box = parse_bounds(bounds, dim)
    return cls(settings, box, seed, warm_start, mode=spec.get("mode", "generational"))


def restore(spec: dict[str, Any], state: dict[str, Any]) -> Optimizer:
    """Rebuild an optimizer from `Optimizer.state()` output so it continues bit for bit.

    Raises:
        ValueError: the spec's algorithm or settings disagree with the state's.
    """
    name, settings = _split_spec(spec)
    cls = optimizer_class(name)
    if not isinstance(state, dict) or state.get("algorithm") != name:
        got = state.get("algorithm") if isinstance(state, dict) else None
        raise ValueError(f"spec.algorithm {name!r} does not match the state's algorithm {got!r}")
    mode = spec.get("mode", "generational")
    if state.get("mode", "generational") != mode:
        raise ValueError(f"spec.mode {mode!r} does not match the state's mode "
                         f"{state.get('mode', 'generational')!r}")
    resolved = cls.resolve_settings(settings)
    stored = state.get("settings", {})
    for key, value in resolved.items():
        if key in settings and stored.get(key) != value:
            raise ValueError(f"settings.{key}: spec has {value!r} but the state was made with "
                             f"{stored.get(key)!r}")
    return cls.from_state(state)
