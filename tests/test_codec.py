"""The array wire format round-trips exactly, compressed or not, and refuses what is not an array."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hushtune.codec import decode_array, encode_array


@pytest.mark.parametrize("compress", [False, True])
@pytest.mark.parametrize(
    "array",
    [
        np.array([0.1, -0.0, np.inf, -np.inf, np.nan, 5e-324, 1.7976931348623157e308]),
        np.arange(24, dtype=np.int64).reshape(2, 3, 4),
        np.arange(6, dtype=">f8").reshape(3, 2),  # big-endian input comes back native, same values
        np.zeros((0, 3)),
        np.array(True),
    ],
)
def test_round_trip_is_bit_exact_through_json(array: np.ndarray, compress: bool) -> None:
    encoded = json.loads(json.dumps(encode_array(array, compress=compress)))
    back = decode_array(encoded)
    assert back.shape == array.shape and back.dtype == array.dtype.newbyteorder("=")
    assert back.tobytes() == array.astype(array.dtype.newbyteorder("=")).tobytes()
    assert back.flags.writeable
    assert ("zlib" in encoded) is compress


def test_compression_shrinks_a_smooth_series() -> None:
    t = np.arange(20_000) * 0.008
    assert len(encode_array(t, compress=True)["b64"]) < 0.5 * len(encode_array(t)["b64"])


def test_uncompressed_format_is_the_optimizer_state_format() -> None:
    # Optimizer states stored before the codec moved must still decode to the same arrays.
    stored = {"dtype": "<f8", "shape": [2], "b64": "AAAAAAAA8D8AAAAAAAAAQA=="}
    assert decode_array(stored).tolist() == [1.0, 2.0]
    assert encode_array(np.array([1.0, 2.0])) == stored


@pytest.mark.parametrize(
    "bad", [{}, {"dtype": "<f8", "shape": [3], "b64": "AAAA"}, {"b64": "x", "zlib": True}]
)
def test_not_an_array_is_a_value_error(bad: dict) -> None:
    with pytest.raises(ValueError, match="not an encoded array"):
        decode_array(bad)
