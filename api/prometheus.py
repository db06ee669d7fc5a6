"""Prometheus text exposition format (version 0.0.4), rendered from plain values.

Kept apart from the queries that produce the numbers, so the format can be tested on its own
against the specification: one `# HELP` and one `# TYPE` line per family, label values escaped
(backslash, double quote, newline), finite floats or `+Inf`/`-Inf`/`NaN`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

CONTENT_TYPE = "text/plain; version=0.0.4; charset=utf-8"


@dataclass(frozen=True)
class Family:
    """One metric family: a name, its help text and type, and labelled samples."""

    name: str
    help: str
    type: str  # "gauge" | "counter"
    samples: list[tuple[Mapping[str, str], float]] = field(default_factory=list)


def _escape_label(value: str) -> str:
    return value.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")


def _escape_help(value: str) -> str:
    return value.replace("\\", "\\\\").replace("\n", "\\n")


def _number(value: float) -> str:
    v = float(value)
    if math.isnan(v):
        return "NaN"
    if math.isinf(v):
        return "+Inf" if v > 0 else "-Inf"
    return repr(v) if not v.is_integer() else str(int(v))


def render(families: Iterable[Family]) -> str:
    """Render families to exposition text (ends with a newline)."""
    lines: list[str] = []
    for fam in families:
        if fam.type not in ("gauge", "counter"):
            raise ValueError(f"type: unsupported metric type {fam.type!r}")
        lines.append(f"# HELP {fam.name} {_escape_help(fam.help)}")
        lines.append(f"# TYPE {fam.name} {fam.type}")
        for labels, value in fam.samples:
            if labels:
                inner = ",".join(f'{k}="{_escape_label(str(v))}"' for k, v in sorted(labels.items()))
                lines.append(f"{fam.name}{{{inner}}} {_number(value)}")
            else:
                lines.append(f"{fam.name} {_number(value)}")
    return "\n".join(lines) + "\n"
