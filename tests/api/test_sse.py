"""Server-Sent Events framing round-trips through the parser."""

from __future__ import annotations

import pytest

from api import sse


def test_event_frames_round_trip() -> None:
    stream = (
        sse.comment()
        + sse.event("progress", {"a": 1, "s": "x\ny"}, event_id=3, retry_ms=500)
        + sse.event("end", [1, 2])
    )
    assert "\n\n" in stream and stream.endswith("\n\n")
    events = sse.parse(stream)
    assert events == [
        {"event": "progress", "data": {"a": 1, "s": "x\ny"}, "id": "3"},
        {"event": "end", "data": [1, 2], "id": None},
    ]


def test_event_rejects_newline_names_and_nan() -> None:
    with pytest.raises(ValueError, match="name"):
        sse.event("a\nb", {})
    with pytest.raises(ValueError):
        sse.event("x", {"v": float("nan")})
