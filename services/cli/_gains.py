"""Where ``evaluate --gains`` and ``tune --warm-start`` take gains from: one syntax for both.

``manual``, ``manual-damped``, ``companion-gwo``, ``ziegler-nichols``, ``controller:ID-or-NAME``,
``study:ID`` (its best trial), inline JSON (``{name: value}`` or 15 numbers), 15 comma-separated
numbers, a JSON file, or ``-`` (stdin). A file or stdin may hold the whole JSON that ``tune --json``,
``studies show --json`` or ``evaluate --json`` print: the gains are picked out of it
(``services.gains.pick``), so ``hushtune tune ... --json | hushtune evaluate --gains -`` works.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Any

from hushtune.errors import FieldError
from services.cli import CliError, _args
from services.gains import as_vector, pick
from services.studies.spec import NAMED_WARM_STARTS

SYNTAX = (
    "manual | manual-damped | companion-gwo | ziegler-nichols | controller:ID-or-NAME | "
    "study:ID (its best) | a JSON file ({name: value}, 15 numbers, or what tune/studies show/evaluate "
    "--json print) | - (stdin) | inline JSON | 15 comma-separated numbers"
)


@dataclass(frozen=True)
class GainsSource:
    """A parsed gains argument: a named set, a stored row, or the gains themselves."""

    kind: str
    """``name``, ``controller``, ``study`` or ``vector``."""
    value: Any
    """The name, the controller id or name, the study id, or the 15-list."""

    @property
    def needs_database(self) -> bool:
        return self.kind in ("controller", "study")


def _vector(data: Any, flag: str, where: str) -> list[float]:
    try:
        return as_vector(pick(data), "gains")
    except FieldError as exc:
        field = exc.field.removeprefix("gains").lstrip(".")
        raise CliError(f"{flag}: {where}{field + ': ' if field else ''}{exc.reason}") from None


def parse_source(text: str, flag: str) -> GainsSource:
    """The source ``text`` names; raises ``CliError`` naming ``flag`` for anything else."""
    stripped = text.strip()
    if stripped in NAMED_WARM_STARTS:
        return GainsSource("name", stripped)
    kind, sep, ref = stripped.partition(":")
    if sep and kind == "controller":
        if not ref:
            raise CliError(f"{flag}: controller: needs an id or a name")
        if ref.isascii() and ref.isdigit():
            if len(ref) > 10 or not 1 <= int(ref) <= _args.MAX_ROW_ID:
                raise CliError(f"{flag}: controller id must be in [1, {_args.MAX_ROW_ID}], got {ref}")
            return GainsSource("controller", int(ref))
        return GainsSource("controller", ref)
    if sep and kind == "study":
        if not (ref.isascii() and ref.isdigit() and len(ref) <= 10 and 1 <= int(ref) <= _args.MAX_ROW_ID):
            raise CliError(f"{flag}: study:ID needs an id in [1, {_args.MAX_ROW_ID}], got {ref!r}")
        return GainsSource("study", int(ref))
    if stripped == "-":
        raw = sys.stdin.read(_args.MAX_JSON_BYTES + 1)
        if len(raw) > _args.MAX_JSON_BYTES:
            raise CliError(f"{flag}: stdin holds more than {_args.MAX_JSON_BYTES} characters")
        if not raw.strip():
            raise CliError(f"{flag}: stdin is empty; pipe in gains JSON, e.g. from `hushtune tune --json`")
        return GainsSource("vector", _vector(_args.parse_json(raw, f"{flag} -"), flag, "stdin: "))
    if stripped.startswith(("{", "[")):
        return GainsSource("vector", _vector(_args.json_or_file(stripped, flag), flag, ""))
    if "," in stripped:
        try:
            numbers = [float(v) for v in stripped.split(",")]
        except ValueError:
            raise CliError(f"{flag}: gains must be 15 comma-separated numbers") from None
        return GainsSource("vector", _vector(numbers, flag, ""))
    if stripped.endswith(".json") or "/" in stripped or _exists(stripped):
        return GainsSource("vector", _vector(_args.read_json_file(stripped, flag), flag, f"{stripped}: "))
    raise CliError(f"{flag}: {text!r} is not one of: {SYNTAX}")


def _exists(path: str) -> bool:
    from pathlib import Path

    return Path(path).exists()


def stored_gains(source: GainsSource, store: Any, flag: str) -> list[float]:
    """The gains of a ``controller:`` or ``study:`` source, read from ``store``."""
    from services.store import queries
    from services.studies.service import get_study

    with store.transaction() as s:
        if source.kind == "controller":
            row = queries.find_controller(s, source.value)
            if row is None:
                raise CliError(f"{flag}: no controller {source.value!r}")
            return _vector([float(g) for g in row.gains], flag, f"controller {source.value}: ")
        study = get_study(s, source.value)  # StudyNotFound: one line, exit 2
        best = queries.best_trial(s, study.id)
        if best is None:
            raise CliError(f"{flag}: study {study.id} has no best trial yet ({study.status})")
        return _vector([float(g) for g in best.gains], flag, f"study {study.id}: ")
