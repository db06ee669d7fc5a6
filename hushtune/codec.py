"""The wire format of arrays: ``{"dtype", "shape", "b64"}`` plus ``"zlib": true`` when compressed.

Little-endian, C order, base64 of the raw IEEE bytes, so float64 values round-trip exactly.
Optimizer state (``services.optimizers``) stores arrays uncompressed; worker results (a trace is
thousands of float64 rows that travel as JSON through Redis and are stored as they arrive)
compress them. The worker encodes, the job service and the optimizers decode, so the format lives
here, beside the shared names, and needs numpy only.
"""

from __future__ import annotations

import base64
import zlib
from typing import Any

import numpy as np


def encode_array(a: Any, *, compress: bool = False) -> dict[str, Any]:
    """Encode an array as ``{"dtype", "shape", "b64"}`` (and ``"zlib": True`` when ``compress``)."""
    arr = np.asarray(a)
    dt = arr.dtype if arr.dtype.byteorder == "|" else arr.dtype.newbyteorder("<")
    data = np.ascontiguousarray(arr, dtype=dt).tobytes()
    if compress:
        data = zlib.compress(data, 6)
    out: dict[str, Any] = {
        "dtype": np.dtype(dt).str,
        "shape": list(arr.shape),
        "b64": base64.b64encode(data).decode("ascii"),
    }
    if compress:
        out["zlib"] = True
    return out


def decode_array(d: dict[str, Any]) -> np.ndarray:
    """Inverse of `encode_array`, compressed or not; a writable native-order copy.

    Raises:
        ValueError: the dict is not an encoded array, or its bytes do not fill its shape.
    """
    try:
        raw = base64.b64decode(d["b64"])
        if d.get("zlib"):
            raw = zlib.decompress(raw)
        a = np.frombuffer(raw, dtype=np.dtype(d["dtype"])).reshape(d["shape"])
    except (KeyError, TypeError, ValueError, zlib.error) as exc:  # binascii.Error is a ValueError
        raise ValueError(f"not an encoded array: {exc}") from exc
    return a.astype(a.dtype.newbyteorder("="), copy=True)
