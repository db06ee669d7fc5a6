"""The wire format of arrays in worker results: ``{"dtype", "shape", "b64", "zlib": true}``.

The format of ``services.optimizers._codec.encode_array`` (little-endian, C order, base64)
with the bytes zlib-compressed first: a trace is a few thousand rows of float64 that
compress well, and results travel as JSON through Redis. The worker may not import
``services``, so the encoder lives here; ``decode_array`` is the inverse for readers.
float64 values round-trip exactly (the bytes are the IEEE values, not decimals).
"""

from __future__ import annotations

import base64
import zlib
from typing import Any

import numpy as np


def encode_array(a: Any) -> dict[str, Any]:
    """Encode an array as ``{"dtype", "shape", "b64", "zlib": True}`` (little-endian, C order)."""
    arr = np.asarray(a)
    dt = arr.dtype if arr.dtype.byteorder == "|" else arr.dtype.newbyteorder("<")
    data = zlib.compress(np.ascontiguousarray(arr, dtype=dt).tobytes(), 6)
    return {
        "dtype": np.dtype(dt).str,
        "shape": list(arr.shape),
        "b64": base64.b64encode(data).decode("ascii"),
        "zlib": True,
    }


def decode_array(d: dict[str, Any]) -> np.ndarray:
    """Inverse of `encode_array` (also reads uncompressed ``encode_array`` dicts without ``zlib``).

    Raises:
        ValueError: the dict is not an encoded array, or its bytes do not fill its shape.
    """
    try:
        raw = base64.b64decode(d["b64"])
        if d.get("zlib"):
            raw = zlib.decompress(raw)
        a = np.frombuffer(raw, dtype=np.dtype(d["dtype"])).reshape(d["shape"])
    except (KeyError, TypeError, zlib.error) as exc:
        raise ValueError(f"not an encoded array: {exc}") from exc
    return a.astype(a.dtype.newbyteorder("="), copy=True)
