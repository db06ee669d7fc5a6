"""Search boxes and the unit-box transform every optimizer works in.

Optimizers see only ``[0, 1]^d``; `Box.from_unit` / `Box.to_unit` map to gains
and back (the idea of Optuna's ``_transform.py``). A gain may be searched on a
log scale, useful when its box spans decades (the wide box, or ``ki_vsp`` in
[1e-6, 400]).

Log scaling with a knee ``c > 0`` (so a lower bound of 0 is allowed)::

    x(u) = lower + c * ((1 + (upper - lower) / c) ** u - 1),   u in [0, 1]

which is uniform in ``log(x - lower + c)``; ``c = (upper - lower) * 1e-4`` by
default, i.e. four decades of resolution above the lower bound.

The paper's presets (Table E.8 companion configuration, gain order pos, alt,
att, hsp, vsp; each Kp, Ki, Kd) are duplicated here as plain constants because
the optimizers never import `sim`; a test checks they equal
``sim/assets/gains_and_bounds.json``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from hushtune.names import GAIN_NAMES
from services.optimizers._codec import decode_array, encode_array

#: Paper test cases 2-3 ("bounded"), per gain in GAIN_NAMES order.
BOUNDED_LOWER: tuple[float, ...] = (1e-4, 0, 0, 0, 0, 0, 0, 1e-4, 0, 1e-4, 0, 0, 0, 1e-6, 1e-6)
BOUNDED_UPPER: tuple[float, ...] = (2, 1, 1, 2, 1, 1, 100, 10, 1, 10, 1, 1, 400, 400, 400)
#: Paper test case 1 ("wide"): every gain in [0, 1e5].
WIDE_LOWER: float = 0.0
WIDE_UPPER: float = 1e5
#: Manual (Ziegler-Nichols) gains of the paper, the usual warm start.
MANUAL_GAINS: tuple[float, ...] = (0.7, 0.01, 0.09, 0.7, 0.0, 0.1, 20.0, 1.0, 0.01, 1.0, 0.01, 0.01,
                                   150.0, 10.0, 1.0)

DEFAULT_LOG_KNEE = 1e-4


@dataclass(frozen=True, eq=False)
class Box:
    """An axis-aligned search box with optional per-coordinate log scaling.

    Attributes:
        lower: float[d], lower bounds.
        upper: float[d], upper bounds (> lower).
        log: bool[d], True where the coordinate is searched on a log scale.
        knee: float[d], log knee ``c`` in gain units (only used where ``log``).
    """

    lower: np.ndarray
    upper: np.ndarray
    log: np.ndarray
    knee: np.ndarray

    @property
    def dim(self) -> int:
        return int(self.lower.shape[0])

    def from_unit(self, u: np.ndarray) -> np.ndarray:
        """Map unit-box points float[n, d] to the box (results clipped into it)."""
        u = np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0)
        span = self.upper - self.lower
        x = self.lower + u * span
        if self.log.any():
            c = self.knee
            ratio = np.log1p(span / c)
            xl = self.lower + c * np.expm1(u * ratio)
            x = np.where(self.log, xl, x)
        return np.clip(x, self.lower, self.upper)

    def to_unit(self, x: np.ndarray) -> np.ndarray:
        """Map box points float[n, d] to the unit box (clipped into [0, 1])."""
        x = np.asarray(x, dtype=np.float64)
        span = self.upper - self.lower
        u = (x - self.lower) / span
        if self.log.any():
            c = self.knee
            ul = np.log1p(np.maximum(x - self.lower, 0.0) / c) / np.log1p(span / c)
            u = np.where(self.log, ul, u)
        return np.clip(u, 0.0, 1.0)

    def clip(self, x: np.ndarray) -> np.ndarray:
        return np.clip(np.asarray(x, dtype=np.float64), self.lower, self.upper)

    def to_dict(self) -> dict[str, Any]:
        return {"lower": encode_array(self.lower), "upper": encode_array(self.upper),
                "log": [bool(b) for b in self.log], "knee": encode_array(self.knee)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Box:
        return cls(decode_array(d["lower"]), decode_array(d["upper"]), np.array(d["log"], dtype=bool),
                   decode_array(d["knee"]))


def make_box(lower: Any, upper: Any, log: Any = False, knee: Any = None, dim: int | None = None) -> Box:
    """Validate bounds and build a `Box`.

    Args:
        lower, upper: scalars or float[d].
        log: bool or bool[d]: log scaling per coordinate.
        knee: None (default ``(upper - lower) * 1e-4``), scalar or float[d], in gain units.
        dim: expected dimension (broadcasts scalars).

    Raises:
        ValueError: naming ``bounds.lower`` / ``bounds.upper`` / ``bounds.log`` when they are
            NaN, infinite, of the wrong length, or lower >= upper.
    """
    lo = np.atleast_1d(np.asarray(lower, dtype=np.float64))
    hi = np.atleast_1d(np.asarray(upper, dtype=np.float64))
    n = dim if dim is not None else max(lo.size, hi.size)
    for name, arr in (("bounds.lower", lo), ("bounds.upper", hi)):
        if arr.ndim != 1 or arr.size not in (1, n):
            raise ValueError(f"{name} must be a scalar or have length {n}, got shape {arr.shape}")
        if np.isnan(arr).any():
            raise ValueError(f"{name} contains NaN at index {int(np.flatnonzero(np.isnan(arr))[0])}")
        if not np.isfinite(arr).all():
            raise ValueError(f"{name} must be finite")
    lo = np.broadcast_to(lo, (n,)).copy()
    hi = np.broadcast_to(hi, (n,)).copy()
    bad = np.flatnonzero(lo >= hi)
    if bad.size:
        i = int(bad[0])
        raise ValueError(f"bounds.lower must be < bounds.upper; index {i}: {lo[i]} >= {hi[i]}")
    lg = np.atleast_1d(np.asarray(log))
    if lg.size not in (1, n) or lg.dtype.kind not in "bi":
        raise ValueError(f"bounds.log must be a bool or {n} bools")
    lg = np.broadcast_to(lg.astype(bool), (n,)).copy()
    if knee is None:
        kn = (hi - lo) * DEFAULT_LOG_KNEE
    else:
        kn = np.broadcast_to(np.asarray(knee, dtype=np.float64), (n,)).copy()
        if not (np.isfinite(kn).all() and (kn > 0).all()):
            raise ValueError("bounds.knee must be finite and > 0")
    return Box(lo, hi, lg, kn)


def preset_box(name: str, log: Any = False) -> Box:
    """The paper's named boxes: ``"bounded"`` (test cases 2-3) or ``"wide"`` (test case 1), 15-D."""
    if name == "bounded":
        return make_box(BOUNDED_LOWER, BOUNDED_UPPER, log=log)
    if name == "wide":
        return make_box(WIDE_LOWER, WIDE_UPPER, log=log, dim=len(GAIN_NAMES))
    raise ValueError(f"bounds: unknown preset {name!r}; use 'bounded', 'wide' or explicit lower/upper")


def parse_bounds(bounds: Any, dim: int) -> Box:
    """Accept a `Box`, a preset name, ``(lower, upper)``, or a dict.

    The dict form is ``{"lower": ..., "upper": ..., "log": ..., "knee": ...}`` or
    ``{"preset": "bounded"|"wide", "log": ...}``.

    Raises:
        ValueError/TypeError naming the bad field.
    """
    if isinstance(bounds, Box):
        box = bounds
    elif isinstance(bounds, str):
        box = preset_box(bounds)
    elif isinstance(bounds, dict):
        unknown = set(bounds) - {"lower", "upper", "log", "knee", "preset"}
        if unknown:
            raise ValueError(f"bounds: unknown field(s) {sorted(unknown)}")
        if "preset" in bounds:
            box = preset_box(bounds["preset"], log=bounds.get("log", False))
        else:
            if "lower" not in bounds or "upper" not in bounds:
                raise ValueError("bounds needs 'lower' and 'upper' (or 'preset')")
            box = make_box(bounds["lower"], bounds["upper"], bounds.get("log", False), bounds.get("knee"),
                           dim=dim)
    elif isinstance(bounds, (tuple, list)) and len(bounds) == 2:
        box = make_box(bounds[0], bounds[1], dim=dim)
    else:
        raise TypeError("bounds must be a Box, 'bounded'/'wide', (lower, upper) or a dict")
    if box.dim != dim:
        raise ValueError(f"bounds has {box.dim} coordinates but dim={dim}")
    return box


def clip_warm_start(box: Box, warm_start: Any) -> np.ndarray:
    """Validate a warm start float[d]; clip it into the box with a warning when outside.

    Raises:
        ValueError: ``warm_start`` of the wrong length or not finite.
    """
    w = np.asarray(warm_start, dtype=np.float64).reshape(-1)
    if w.size != box.dim:
        raise ValueError(f"warm_start must have {box.dim} values, got {w.size}")
    if not np.isfinite(w).all():
        raise ValueError("warm_start must be finite")
    c = box.clip(w)
    if not np.array_equal(c, w):
        idx = np.flatnonzero(c != w).tolist()
        warnings.warn(f"warm_start outside the bounds at indices {idx}; clipped into the box",
                      UserWarning, stacklevel=3)
    return c

