"""DNN rotor surrogate: numba inference of the MLP trained by `sim.rotor.train` (no torch).

Paper Section 2.1 / Table 1 replace the BEMT in the loop by a small MLP on
(RPM, V_inf). Ours keeps those inputs but learns the BEMT's non-dimensional
coefficients as smooth functions of the advance ratio J = V_inf / (n D)
(issue 2's hint), and builds the outputs from them:

    features  x = (J / J_0, RPM / 4000), normalized with the training mean/std
    network   (g, C_Q) = MLP(x),     g = C_T / (1 - J / J_0)
    outputs   C_T = (1 - J / J_0) g, T = C_T rho n^2 D^4, Q = C_Q rho n^2 D^5, P = Q omega

J_0 is the BEMT's zero-thrust advance ratio (stored with the weights).
Factoring the known simple zero out of C_T keeps the relative error of T flat
up to the edge of the propulsive state; beyond it (J >= J_0) and at 0 RPM all
outputs are 0, the same rule as `BemtRotor.forces`.

The weights live in `sim/assets/rotor_surrogate.npz` (see `save_surrogate`).
"""

from __future__ import annotations

import json
import math
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from sim._jit import njit
from sim.rotor._types import Forces, Operand
from sim.rotor.bemt import RPM_TO_RAD_S, coefficients
from sim.rotor.geometry import ASSETS

SURROGATE_FILE = ASSETS / "rotor_surrogate.npz"
ACTIVATIONS = ("relu", "leaky_relu", "hardtanh")
_LEAKY = 0.01
# No `nnan`/`ninf`: inputs are checked finite before the MLP runs (style.md, fastmath flag by flag).
_FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}
_ERRORS = {
    1: "rpm: must be finite (got NaN or inf)",
    2: "rpm: must be >= 0",
    3: "rpm: outside the surrogate's trained range 0..{rpm_max:g}",
    4: "v_inf: must be finite (got NaN or inf)",
    5: "v_inf: must be >= 0",
    6: "v_inf: outside the surrogate's trained range 0..{v_max:g} m/s",
}


@njit
def _check(rpm, v_inf, rpm_max, v_max):
    """Error code of the first bad input (0 = all fine); kept out of the fastmath kernel."""
    for k in range(rpm.shape[0]):
        r, v = rpm[k], v_inf[k]
        if not math.isfinite(r):
            return 1
        if r < 0.0:
            return 2
        if r > rpm_max:
            return 3
        if not math.isfinite(v):
            return 4
        if v < 0.0:
            return 5
        if v > v_max:
            return 6
    return 0


@njit(fastmath=_FASTMATH)
def _mlp(x, flat, sizes, act, out):
    """MLP forward pass, feature-major: x[2, m] -> out[2, m]; ping-pong buffers, contiguous over points.

    Piecewise-linear activations only: one compare per unit keeps the layer
    cost at its multiply-adds (a libm tanh or exp per unit would cost more than
    the whole layer and does not vectorize here).
    """
    m = x.shape[1]
    width = 0
    for s in sizes:
        width = max(width, s)
    buf_a = np.empty((width, m))
    buf_b = np.empty((width, m))
    acc = np.empty(m)
    for i in range(x.shape[0]):
        for p in range(m):
            buf_a[i, p] = x[i, p]
    off = 0
    n_layers = sizes.shape[0] - 1
    for layer in range(n_layers):
        n_in, n_out = sizes[layer], sizes[layer + 1]
        src = buf_a if layer % 2 == 0 else buf_b
        dst = buf_b if layer % 2 == 0 else buf_a
        b_off = off + n_in * n_out
        hidden = layer < n_layers - 1
        for o in range(n_out):
            b = flat[b_off + o]
            for p in range(m):
                acc[p] = b
            for i in range(n_in):
                w = flat[off + o * n_in + i]
                row = src[i]
                for p in range(m):
                    acc[p] += w * row[p]
            d = dst[o]
            if not hidden:
                for p in range(m):
                    d[p] = acc[p]
            elif act == 0:
                for p in range(m):
                    d[p] = max(acc[p], 0.0)
            elif act == 1:
                for p in range(m):
                    d[p] = acc[p] if acc[p] > 0.0 else _LEAKY * acc[p]
            else:
                for p in range(m):
                    d[p] = min(max(acc[p], -1.0), 1.0)
        off = b_off + n_out
    fin = buf_b if (n_layers - 1) % 2 == 0 else buf_a
    for p in range(m):
        out[0, p] = fin[0, p]
        out[1, p] = fin[1, p]


@njit
def surrogate_kernel(
    rpm, v_inf, flat, sizes, act, x_mean, x_std, y_mean, y_std, j0, rho, diameter, rpm_max, v_max,
    thrust, torque,
):
    """Surrogate T [N], Q [N m] for N points (flat arrays); returns an error code (0 = ok)."""
    code = _check(rpm, v_inf, rpm_max, v_max)
    if code:
        return code
    n = rpm.shape[0]
    # Points inside the propulsive state get the network; all others are exactly 0.
    idx = np.empty(n, dtype=np.int64)
    m = 0
    for k in range(n):
        thrust[k] = 0.0
        torque[k] = 0.0
        if rpm[k] > 0.0 and v_inf[k] < j0 * (rpm[k] / 60.0) * diameter:
            idx[m] = k
            m += 1
    if m == 0:
        return 0
    x = np.empty((2, m))
    jr = np.empty(m)
    for p in range(m):
        k = idx[p]
        jr[p] = v_inf[k] / ((rpm[k] / 60.0) * diameter) / j0
        x[0, p] = (jr[p] - x_mean[0]) / x_std[0]
        x[1, p] = (rpm[k] / rpm_max - x_mean[1]) / x_std[1]
    y = np.empty((2, m))
    _mlp(x, flat, sizes, act, y)
    scale = rho * diameter**4
    for p in range(m):
        k = idx[p]
        n2 = (rpm[k] / 60.0) ** 2
        ct = (1.0 - jr[p]) * (y[0, p] * y_std[0] + y_mean[0])
        cq = y[1, p] * y_std[1] + y_mean[1]
        if ct > 0.0:
            thrust[k] = ct * scale * n2
            torque[k] = max(cq, 0.0) * scale * diameter * n2
    return 0


class SurrogateRotor:
    """The DNN surrogate as a `RotorModel` (the default rotor model).

    Args:
        path: weights file; defaults to `sim/assets/rotor_surrogate.npz`.
    """

    kind = "surrogate"

    def __init__(self, path: Path | str | None = None) -> None:
        p = _load(str(path or SURROGATE_FILE))
        self._args = p["args"]
        self.metadata: dict = p["metadata"]
        self.rho: float = p["rho"]
        self.diameter: float = p["diameter"]
        self.rpm_max: float = p["rpm_max"]
        self.v_max: float = p["v_max"]
        self.j0: float = p["j0"]

    def forces(self, rpm: Operand, v_inf: Operand) -> Forces:
        """Thrust T [N], torque Q [N m], power P = Q omega [W] over broadcast arrays.

        Raises:
            ValueError: naming the argument, for NaN/inf, negative or out-of-range inputs.
        """
        r = np.asarray(rpm, dtype=np.float64)
        v = np.asarray(v_inf, dtype=np.float64)
        if r.shape != v.shape:
            try:
                r, v = np.broadcast_arrays(r, v)
            except ValueError:
                raise ValueError(f"rpm, v_inf: shapes {r.shape} and {v.shape} do not broadcast") from None
        shape = r.shape
        rf = np.ascontiguousarray(r).reshape(-1)
        vf = np.ascontiguousarray(v).reshape(-1)
        t = np.empty(rf.shape[0])
        q = np.empty(rf.shape[0])
        args = (rf, vf, *self._args, t, q)
        code = surrogate_kernel(*args)
        if code:
            raise ValueError(_ERRORS[code].format(rpm_max=self.rpm_max, v_max=self.v_max))
        thrust = t.reshape(shape)
        torque = q.reshape(shape)
        return thrust, torque, torque * (r * RPM_TO_RAD_S)

    def evaluate(self, rpm: Operand, v_inf: Operand) -> dict[str, np.ndarray]:
        """All six outputs (T, Q, P, CT, CQ, CP) as a dict of arrays."""
        t, q, _ = self.forces(rpm, v_inf)
        r = np.broadcast_to(np.asarray(rpm, dtype=float), t.shape)
        return coefficients(t, q, r, self.rho, self.diameter)


@lru_cache(maxsize=4)
def _load(path: str) -> dict:
    if not Path(path).is_file():
        raise FileNotFoundError(f"{path}: no surrogate weights; run `python -m sim.rotor.train`")
    with np.load(path, allow_pickle=False) as z:
        sizes = z["sizes"].astype(np.int64)
        flat = np.concatenate(
            [np.concatenate([z[f"W{i}"].ravel(), z[f"b{i}"].ravel()]) for i in range(len(sizes) - 1)]
        ).astype(np.float64)
        act = str(z["activation"])
        if act not in ACTIVATIONS:
            raise ValueError(f"{path}: unknown activation {act!r}")
        scalars = {k: float(z[k]) for k in ("j0", "rho", "diameter", "rpm_max", "v_max")}
        metadata = json.loads(str(z["metadata"]))
        args = (
            flat, sizes, ACTIVATIONS.index(act), z["x_mean"].astype(float), z["x_std"].astype(float),
            z["y_mean"].astype(float), z["y_std"].astype(float), scalars["j0"], scalars["rho"],
            scalars["diameter"], scalars["rpm_max"], scalars["v_max"],
        )
    return {"args": args, "metadata": metadata, **scalars}


def save_surrogate(
    path: Path | str,
    weights: list[np.ndarray],
    biases: list[np.ndarray],
    activation: str,
    x_mean: np.ndarray,
    x_std: np.ndarray,
    y_mean: np.ndarray,
    y_std: np.ndarray,
    j0: float,
    rho: float,
    diameter: float,
    rpm_max: float,
    v_max: float,
    metadata: dict,
) -> None:
    """Write surrogate weights: W_i has shape (out, in) as in torch.nn.Linear, b_i shape (out,)."""
    if activation not in ACTIVATIONS:
        raise ValueError(f"activation: must be one of {ACTIVATIONS}, got {activation!r}")
    sizes = [weights[0].shape[1]] + [w.shape[0] for w in weights]
    arrays: dict[str, Any] = {f"W{i}": np.asarray(w, dtype=np.float64) for i, w in enumerate(weights)}
    arrays |= {f"b{i}": np.asarray(b, dtype=np.float64) for i, b in enumerate(biases)}
    np.savez_compressed(
        path, sizes=np.asarray(sizes, dtype=np.int64), activation=np.str_(activation),
        x_mean=x_mean, x_std=x_std, y_mean=y_mean, y_std=y_std, j0=np.float64(j0), rho=np.float64(rho),
        diameter=np.float64(diameter), rpm_max=np.float64(rpm_max), v_max=np.float64(v_max),
        metadata=np.str_(json.dumps(metadata, sort_keys=True)), **arrays,
    )
    _load.cache_clear()
