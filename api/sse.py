"""Server-Sent Events framing (the `text/event-stream` format of the HTML standard).

An event is `id:`, `event:` and one `data:` line per line of payload, ended by a blank line;
a line starting with `:` is a comment, used as a keep-alive so proxies do not close idle streams.
"""

from __future__ import annotations

import json
from typing import Any

MEDIA_TYPE = "text/event-stream"


def event(name: str, data: Any, event_id: str | int | None = None, retry_ms: int | None = None) -> str:
    """Frame one event; `data` is JSON-encoded (compact, no NaN)."""
    if "\n" in name or "\r" in name:
        raise ValueError("name: event names cannot contain newlines")
    payload = json.dumps(data, separators=(",", ":"), allow_nan=False)
    lines = []
    if event_id is not None:
        lines.append(f"id: {event_id}")
    if retry_ms is not None:
        lines.append(f"retry: {int(retry_ms)}")
    lines.append(f"event: {name}")
    lines.extend(f"data: {line}" for line in payload.splitlines() or [""])
    return "\n".join(lines) + "\n\n"


def comment(text: str = "keep-alive") -> str:
    """A comment line (ignored by clients)."""
    return f": {text}\n\n"


def parse(stream: str) -> list[dict[str, Any]]:
    """Parse a text/event-stream into `{"event", "data", "id"}` dicts (for tests and the CLI)."""
    out = []
    for block in stream.replace("\r\n", "\n").split("\n\n"):
        name, data, eid = "message", [], None
        for line in block.split("\n"):
            if not line or line.startswith(":"):
                continue
            key, _, value = line.partition(":")
            value = value[1:] if value.startswith(" ") else value
            if key == "event":
                name = value
            elif key == "data":
                data.append(value)
            elif key == "id":
                eid = value
        if data:
            out.append({"event": name, "data": json.loads("\n".join(data)), "id": eid})
    return out
