"""The optimizer base: ask / tell / state bookkeeping shared by every algorithm.

Call order::

    opt = make_optimizer(spec, dim, bounds, seed, warm_start)
    X = opt.ask(n)        # float[n, dim] inside the box
    opt.tell(X, costs)    # any subset of asked rows, any order, costs may be inf
    blob = opt.state()    # JSON-able dict
    opt = restore(spec, blob)

A subclass implements four hooks, all in the unit box ``[0, 1]^dim``:

- ``_init()``: build the algorithm state from ``self.settings`` and ``self.rng``.
- ``_ask(n) -> (U float[n, d], tags int[n, 2])``: the next candidates; the tags
  (e.g. generation and slot) come back with each row in ``_tell``.
- ``_tell(U, tags, costs)``: costs float[m], ``+inf`` for failed/NaN evaluations; for a
  multi-objective method (``MULTI_OBJECTIVE = True``) float[m, k], one objective vector per
  row, every objective minimized.
- ``_state() -> dict`` / ``_load(dict)``: JSON-able algorithm state.

The base keeps the asked-but-not-told rows, matches told rows to them (by exact
value, so the algorithm receives the unit coordinates it produced, free of
transform round-off), the best point so far, counters and the warm start.
All randomness comes from ``self.rng`` (or generators the subclass stores in
its state), so a restored optimizer continues bit for bit.

Modes (``mode``, issue 14): ``"generational"`` (default) is the behaviour every optimizer
always had. ``"asynchronous"`` is for a scheduler that tells each result as it arrives and
asks one replacement per result (``services.studies.asynchronous``): GA, PSO, GWO and CMA-ES
switch to their steady-state / asynchronous variants (see their modules); BO (constant liar
over pending points), random search, SAC and TD3 already take asks of any size and tells of
any subset in any order, and keep their update as it is (the generic fallback: SAC/TD3 train
on each told result as it arrives, exactly as they do on a partial batch). The mode is part
of the state only when asynchronous, so a generational state is unchanged to the byte.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np

from hushtune.errors import FieldError
from services.optimizers._codec import (
    decode_array,
    decode_float,
    decode_rng,
    encode_array,
    encode_float,
    encode_rng,
)
from services.optimizers.box import Box, clip_warm_start

STATE_FORMAT = 1
#: Settings every algorithm accepts (used by budget-aware schedules such as GWO's ``a``).
COMMON_SETTINGS: dict[str, Any] = {"planned_evaluations": None}

# Documented caps of the size settings: each bounds what the optimizer allocates (its state is
# written to the database after every ask and tell) or how long one ask may take.
MAX_POPULATION = 1024
"""Largest population of GA, PSO, GWO and CMA-ES (the scheduler's ``MAX_BATCH_SIZE``)."""
MAX_PLANNED_EVALUATIONS = 1_000_000
"""Largest ``planned_evaluations`` (the study budget's own cap, ``MAX_EVALUATIONS``)."""
MODES = ("generational", "asynchronous")
"""How the scheduler drives an optimizer (module docstring)."""


def _shown(value: Any) -> str:
    """``repr(value)``, shortened so that a huge input makes a short message."""
    if isinstance(value, int) and abs(value) >= 10**30:
        return f"an integer of {value.bit_length()} bits"
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _check_number(name: str, value: Any, lo: float | None = None, hi: float | None = None,
                  integer: bool = False, lo_open: bool = False) -> None:
    """Raise :class:`FieldError` naming ``settings.<name>`` unless value is a number in range.

    ``FieldError`` is a ``ValueError``, so callers that guard against bad values keep working.
    Python ints are compared exactly (an int past the float range is refused, not overflowed).
    """
    field = f"settings.{name}"
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise FieldError(field, f"must be a number, got {_shown(value)}")
    if isinstance(value, (int, np.integer)):
        value = int(value)
    elif not math.isfinite(float(value)):
        raise FieldError(field, f"must be finite, got {_shown(value)}")
    elif integer and float(value) != int(value):
        raise FieldError(field, f"must be an integer, got {_shown(value)}")
    if lo is not None and (value <= lo if lo_open else value < lo):
        raise FieldError(field, f"must be {'>' if lo_open else '>='} {lo}, got {_shown(value)}")
    if hi is not None and value > hi:
        raise FieldError(field, f"must be <= {hi}, got {_shown(value)}")


class Optimizer(ABC):
    """Base of every hushtune optimizer (see the module docstring for the call order).

    Attributes:
        algorithm: registry name.
        DEFAULTS: the algorithm's settings and their defaults (the paper's where it gives them).
        ALIASES: alternative setting names (e.g. the paper's ``swarm`` for PSO's population).
    """

    algorithm: ClassVar[str] = ""
    MULTI_OBJECTIVE: ClassVar[bool] = False
    """True when `tell` takes an objective vector per row (NSGA-II, SMS-EMOA, ParEGO)."""
    DEFAULTS: ClassVar[dict[str, Any]] = {}
    ALIASES: ClassVar[dict[str, str]] = {}

    # --- construction -------------------------------------------------------------------------
    def __init__(self, settings: dict[str, Any] | None, box: Box, seed: int,
                 warm_start: Any = None, mode: str = "generational") -> None:
        if mode not in MODES:
            raise FieldError("mode", f"must be one of {list(MODES)}, got {_shown(mode)}")
        self.mode = mode
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
        self.settings = self.resolve_settings(settings)
        self.box = box
        self.dim = box.dim
        self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)
        if warm_start is None:
            self._warm_x: np.ndarray | None = None
            self._warm_u: np.ndarray | None = None
        else:
            self._warm_x = clip_warm_start(box, warm_start)
            self._warm_u = box.to_unit(self._warm_x[None, :])[0]
        self._warm_pending = self._warm_u is not None
        self._reset_bookkeeping()
        self._init()

    @classmethod
    def resolve_settings(cls, given: dict[str, Any] | None) -> dict[str, Any]:
        """Merge ``given`` over the defaults and validate; raises ValueError naming the field."""
        if given is None:
            given = {}
        if not isinstance(given, dict):
            raise TypeError(f"settings must be a dict, got {type(given).__name__}")
        out = {**COMMON_SETTINGS, **cls.DEFAULTS}
        for key, value in given.items():
            name = cls.ALIASES.get(key, key)
            if name not in out:
                allowed = sorted(set(out) | set(cls.ALIASES))
                raise FieldError(f"settings.{key}",
                                 f"is not a setting of {cls.algorithm!r}; allowed: {allowed}")
            out[name] = value.item() if isinstance(value, np.generic) else value
        pe = out["planned_evaluations"]
        if pe is not None:
            _check_number("planned_evaluations", pe, lo=1, hi=MAX_PLANNED_EVALUATIONS, integer=True)
            out["planned_evaluations"] = int(pe)
        cls.check_settings(out)
        return out

    @classmethod
    def check_settings(cls, s: dict[str, Any]) -> None:
        """Validate algorithm settings (override); raise FieldError naming ``settings.<key>``."""
        del s  # nothing to check beyond the common settings

    def _reset_bookkeeping(self) -> None:
        self._pending: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._index: dict[bytes, list[int]] = {}
        self._next_id = 0
        self.n_asked = 0
        self.n_told = 0
        self.best_x: np.ndarray | None = None
        self.best_cost = math.inf
        self.n_objectives: int | None = None  # fixed by the first tell of a multi-objective method

    # --- hooks ----------------------------------------------------------------------------------
    @abstractmethod
    def _init(self) -> None: ...

    @abstractmethod
    def _ask(self, n: int) -> tuple[np.ndarray, np.ndarray]: ...

    @abstractmethod
    def _tell(self, U: np.ndarray, tags: np.ndarray, costs: np.ndarray) -> None: ...

    @abstractmethod
    def _state(self) -> dict[str, Any]: ...

    @abstractmethod
    def _load(self, d: dict[str, Any]) -> None: ...

    # --- public API -----------------------------------------------------------------------------
    def ask(self, n: int = 1) -> np.ndarray:
        """Return ``n`` new candidates, float[n, dim], inside the box."""
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"n must be a positive integer, got {n!r}")
        n = int(n)
        U, tags = self._ask(n)
        U = np.clip(np.asarray(U, dtype=np.float64).reshape(n, self.dim), 0.0, 1.0)
        tags = np.asarray(tags, dtype=np.int64).reshape(n, 2)
        X = self.box.from_unit(U)
        if self._warm_u is not None:
            # The warm start is handed out exactly as given (clipped), not via the transform.
            is_warm = (self._warm_u == U).all(axis=1)
            X[is_warm] = self._warm_x
        for i in range(n):
            pid = self._next_id
            self._next_id += 1
            self._pending[pid] = (U[i].copy(), X[i].copy(), tags[i].copy())
            self._index.setdefault(X[i].tobytes(), []).append(pid)
        self.n_asked += n
        return X

    def tell(self, X: Any, costs: Any) -> None:
        """Report costs for asked rows (any subset, any order).

        Args:
            X: float[m, dim], rows previously returned by `ask` and not yet told.
            costs: float[m]; NaN and +inf are treated as +inf (a failed evaluation). A
                multi-objective method (``MULTI_OBJECTIVE``) also takes float[m, k]: one vector
                of k minimized objectives per row (k fixed by the first tell; float[m] is k = 1).
                Its ``best_x`` / ``best_cost`` follow the first objective.

        Raises:
            ValueError: a row that was not asked (or was already told), shape mismatch (a vector
                tell to a single-objective method among them), -inf cost, or a change of k.
        """
        X = np.asarray(X, dtype=np.float64)
        if X.ndim == 1:
            X = X[None, :]
        c = np.asarray(costs, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != self.dim:
            raise ValueError(f"X must have shape (m, {self.dim}), got {X.shape}")
        # A vector tell to a single-objective method fails the length check below.
        c = self._objective_matrix(c, X.shape[0]) if self.MULTI_OBJECTIVE else c.reshape(-1)
        if c.shape[0] != X.shape[0]:
            raise ValueError(f"costs has {c.shape[0]} values for {X.shape[0]} rows of X")
        if np.any(c == -np.inf):
            raise ValueError("costs must not be -inf")
        c = np.where(np.isnan(c), np.inf, c)
        ids = self._match(X)
        U = np.stack([self._pending[i][0] for i in ids]) if ids else np.zeros((0, self.dim))
        tags = np.stack([self._pending[i][2] for i in ids]) if ids else np.zeros((0, 2), np.int64)
        Xs = [self._pending[i][1] for i in ids]
        for i in ids:
            key = self._pending[i][1].tobytes()
            self._index[key].remove(i)
            if not self._index[key]:
                del self._index[key]
            del self._pending[i]
        primary = c[:, 0] if c.ndim == 2 else c
        for x, cost in zip(Xs, primary, strict=True):
            if cost < self.best_cost:
                self.best_cost = float(cost)
                self.best_x = x.copy()
        self.n_told += len(ids)
        if ids:
            self._tell(U, tags, c)

    def _objective_matrix(self, c: np.ndarray, m: int) -> np.ndarray:
        """Costs of a multi-objective tell as float[m, k], k checked against earlier tells."""
        if c.ndim == 1 and c.shape[0] == m:
            c = c[:, None]
        if c.ndim != 2 or c.shape[0] != m or c.shape[1] < 1:
            raise ValueError(f"costs must have shape ({m},) or ({m}, k), got {c.shape}")
        if self.n_objectives is None:
            self.n_objectives = int(c.shape[1])
        elif c.shape[1] != self.n_objectives:
            raise ValueError(f"costs has {c.shape[1]} objectives; earlier tells had {self.n_objectives}")
        return c

    def _match(self, X: np.ndarray) -> list[int]:
        """Pending ids for the rows of X: exact match first, then a 1e-12 relative tolerance."""
        used: set[int] = set()
        ids: list[int] = []
        for r, x in enumerate(X):
            cand = [i for i in self._index.get(x.tobytes(), []) if i not in used]
            if not cand:
                tol = 1e-12 * (self.box.upper - self.box.lower)
                cand = [i for i, (_, px, _) in self._pending.items()
                        if i not in used and np.all(np.abs(px - x) <= tol)]
            if not cand:
                raise ValueError(f"tell: row {r} of X was not asked or was already told")
            used.add(cand[0])
            ids.append(cand[0])
        return ids

    @property
    def n_pending(self) -> int:
        """Rows asked but not yet told."""
        return len(self._pending)

    def _consume_warm(self) -> np.ndarray | None:
        """The unit-box warm start, once; None afterwards or without a warm start."""
        if not self._warm_pending:
            return None
        self._warm_pending = False
        return self._warm_u

    @property
    def asynchronous(self) -> bool:
        """Whether the optimizer runs its asynchronous variant (module docstring)."""
        return self.mode == "asynchronous"

    @property
    def planned_evaluations(self) -> int | None:
        return self.settings.get("planned_evaluations")

    # --- state ----------------------------------------------------------------------------------
    def state(self) -> dict[str, Any]:
        """Everything needed to continue exactly: a JSON-able dict (see `restore`)."""
        ids = sorted(self._pending)
        pend = {
            "ids": ids,
            "U": encode_array(np.stack([self._pending[i][0] for i in ids]) if ids
                              else np.zeros((0, self.dim))),
            "X": encode_array(np.stack([self._pending[i][1] for i in ids]) if ids
                              else np.zeros((0, self.dim))),
            "tags": encode_array(np.stack([self._pending[i][2] for i in ids]) if ids
                                 else np.zeros((0, 2), np.int64)),
        }
        out = {
            "format": STATE_FORMAT,
            "algorithm": self.algorithm,
            "settings": dict(self.settings),
            "box": self.box.to_dict(),
            "seed": self.seed,
            "rng": encode_rng(self.rng),
            "warm": None if self._warm_x is None else {"x": encode_array(self._warm_x),
                                                        "u": encode_array(self._warm_u),
                                                        "pending": self._warm_pending},
            "counters": {"n_asked": self.n_asked, "n_told": self.n_told, "next_id": self._next_id,
                         **({} if self.n_objectives is None else {"n_objectives": self.n_objectives})},
            "best": {"x": None if self.best_x is None else encode_array(self.best_x),
                     "cost": encode_float(self.best_cost)},
            "pending": pend,
            "algo": self._state(),
        }
        if self.asynchronous:
            out["mode"] = self.mode
        return out

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> Optimizer:
        """Rebuild an optimizer from `state()` output (the inverse of `state`)."""
        if not isinstance(state, dict) or state.get("format") != STATE_FORMAT:
            got = state.get("format") if isinstance(state, dict) else type(state).__name__
            raise ValueError(f"state: unsupported format {got!r}; expected a dict from Optimizer.state()")
        obj = cls.__new__(cls)
        obj.mode = str(state.get("mode", "generational"))
        obj.settings = cls.resolve_settings(state["settings"])
        obj.box = Box.from_dict(state["box"])
        obj.dim = obj.box.dim
        obj.seed = int(state["seed"])
        obj.rng = decode_rng(state["rng"])
        w = state["warm"]
        obj._warm_x = None if w is None else decode_array(w["x"])
        obj._warm_u = None if w is None else decode_array(w["u"])
        obj._warm_pending = False if w is None else bool(w["pending"])
        obj._reset_bookkeeping()
        cnt = state["counters"]
        obj.n_asked, obj.n_told, obj._next_id = int(cnt["n_asked"]), int(cnt["n_told"]), int(cnt["next_id"])
        obj.n_objectives = int(cnt["n_objectives"]) if "n_objectives" in cnt else None
        b = state["best"]
        obj.best_x = None if b["x"] is None else decode_array(b["x"])
        obj.best_cost = decode_float(b["cost"])
        p = state["pending"]
        U, X, T = decode_array(p["U"]), decode_array(p["X"]), decode_array(p["tags"])
        for k, pid in enumerate(p["ids"]):
            obj._pending[int(pid)] = (U[k], X[k], T[k])
            obj._index.setdefault(X[k].tobytes(), []).append(int(pid))
        obj._load(state["algo"])
        return obj


def finite_costs(costs: np.ndarray, penalty_gap: float = 1.0) -> np.ndarray:
    """Replace +inf by (largest finite cost) + gap * (spread or 1), for rank-based updates."""
    c = np.asarray(costs, dtype=np.float64)
    fin = np.isfinite(c)
    if fin.all():
        return c.copy()
    if not fin.any():
        return np.zeros_like(c)
    top = float(c[fin].max())
    spread = float(top - c[fin].min()) or 1.0
    return np.where(fin, c, top + penalty_gap * spread)


def robust_standardize(y: np.ndarray) -> np.ndarray:
    """Clip at median + 5 IQR (inf included), then standardize to zero mean, unit std."""
    fin = np.isfinite(y)
    if not fin.any():
        return np.zeros_like(y)
    q25, med, q75 = np.percentile(y[fin], [25, 50, 75])
    top = med + 5.0 * max(q75 - q25, 1e-12 * max(abs(med), 1.0))
    top = min(top, float(y[fin].max()))
    yc = np.minimum(np.where(fin, y, top), top)
    sd = yc.std()
    return (yc - yc.mean()) / (sd if sd > 0 else 1.0)
