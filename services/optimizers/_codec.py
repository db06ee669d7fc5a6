"""JSON encoding of optimizer state: arrays, bit-generator state, plain numbers.

Optimizer state is data, not pickles: every value `state()` returns survives
``json.loads(json.dumps(...))`` and decodes bit for bit. Arrays travel as
little-endian base64 (``hushtune.codec``, uncompressed: exact and ~3x smaller than decimal
lists); 128-bit bit-generator integers travel as hex strings so that any JSON consumer
(JavaScript, JSONB) keeps them exact.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hushtune.codec import decode_array, encode_array

__all__ = ["decode_array", "encode_array"]


def _hexify(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _hexify(v) for k, v in obj.items()}
    if isinstance(obj, bool):
        return obj
    if isinstance(obj, int):
        return {"hex": hex(obj)}
    return obj


def _unhexify(obj: Any) -> Any:
    if isinstance(obj, dict):
        if set(obj) == {"hex"}:
            return int(obj["hex"], 16)
        return {k: _unhexify(v) for k, v in obj.items()}
    return obj


def encode_rng(rng: np.random.Generator) -> dict[str, Any]:
    """Encode a numpy ``Generator``'s bit-generator state (PCG64 and friends)."""
    return _hexify(rng.bit_generator.state)


def decode_rng(d: dict[str, Any]) -> np.random.Generator:
    """Rebuild a ``Generator`` from `encode_rng` output."""
    state = _unhexify(d)
    bitgen = getattr(np.random, state["bit_generator"])()
    bitgen.state = state
    return np.random.Generator(bitgen)


def encode_random_state(rs: np.random.RandomState) -> dict[str, Any]:
    """Encode a legacy ``RandomState`` (used inside the `cmaes` package)."""
    name, keys, pos, has_gauss, cached = rs.get_state(legacy=True)
    return {"name": name, "keys": encode_array(keys), "pos": int(pos), "has_gauss": int(has_gauss),
            "cached_gaussian": float(cached)}


def decode_random_state(d: dict[str, Any]) -> np.random.RandomState:
    """Inverse of `encode_random_state`."""
    rs = np.random.RandomState()
    rs.set_state((d["name"], decode_array(d["keys"]), d["pos"], d["has_gauss"], d["cached_gaussian"]))
    return rs


def encode_value(v: Any) -> Any:
    """Encode a scalar/array/None/RandomState with a type tag so it decodes to the same type."""
    if v is None:
        return {"t": "none"}
    if isinstance(v, np.ndarray):
        return {"t": "ndarray", "v": encode_array(v)}
    if isinstance(v, np.random.RandomState):
        return {"t": "randomstate", "v": encode_random_state(v)}
    if isinstance(v, np.random.Generator):
        return {"t": "generator", "v": encode_rng(v)}
    if isinstance(v, (bool, np.bool_)):
        return {"t": "bool", "v": bool(v)}
    if isinstance(v, np.floating):
        return {"t": "npfloat", "dtype": v.dtype.str, "v": encode_array(np.asarray(v))}
    if isinstance(v, np.integer):
        return {"t": "npint", "dtype": v.dtype.str, "v": int(v)}
    if isinstance(v, int):
        return {"t": "int", "v": v}
    if isinstance(v, float):
        return {"t": "float", "v": encode_array(np.asarray(v))}  # base64 keeps inf/nan JSON-safe
    if isinstance(v, str):
        return {"t": "str", "v": v}
    raise TypeError(f"encode_value: cannot encode value of type {type(v).__name__}")


def decode_value(d: dict[str, Any]) -> Any:
    """Inverse of `encode_value`."""
    t = d["t"]
    if t == "none":
        return None
    if t == "ndarray":
        return decode_array(d["v"])
    if t == "randomstate":
        return decode_random_state(d["v"])
    if t == "generator":
        return decode_rng(d["v"])
    if t == "bool":
        return bool(d["v"])
    if t == "npfloat":
        return decode_array(d["v"])[()].astype(np.dtype(d["dtype"]))
    if t == "npint":
        return np.dtype(d["dtype"]).type(d["v"])
    if t == "int":
        return int(d["v"])
    if t == "float":
        return float(decode_array(d["v"])[()])
    if t == "str":
        return str(d["v"])
    raise ValueError(f"decode_value: unknown type tag {t!r}")


def encode_float(x: float) -> Any:
    """A float as JSON: plain number when finite, else the strings "inf"/"-inf"/"nan"."""
    x = float(x)
    if np.isfinite(x):
        return x
    return "nan" if np.isnan(x) else ("inf" if x > 0 else "-inf")


def decode_float(v: Any) -> float:
    """Inverse of `encode_float`."""
    return float(v)
