"""Prometheus exposition format against the text-format rules."""

from __future__ import annotations

import math
import re

from api.prometheus import Family, render

SAMPLE = re.compile(r'^[a-zA-Z_:][a-zA-Z0-9_:]*(\{([a-zA-Z_][a-zA-Z0-9_]*="([^"\\]|\\.)*",?)*\})? \S+$')


def test_render_families_labels_and_escaping() -> None:
    text = render(
        [
            Family("a_total", "Line one\nline two", "counter", [({}, 3.0)]),
            Family("b", "Gauge.", "gauge", [({"status": 'x"y\\z\nw'}, 0.25), ({"status": "ok"}, math.inf)]),
        ]
    )
    lines = text.splitlines()
    assert text.endswith("\n")
    assert lines[0] == "# HELP a_total Line one\\nline two"
    assert lines[1] == "# TYPE a_total counter"
    assert lines[2] == "a_total 3"
    assert lines[5] == 'b{status="x\\"y\\\\z\\nw"} 0.25'
    assert lines[6] == 'b{status="ok"} +Inf'
    for line in lines:
        assert line.startswith("#") or SAMPLE.match(line), line
