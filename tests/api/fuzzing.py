"""Our own API fuzzer: valid requests with exactly one field corrupted, and stateful schemathesis runs.

Shared by ``tests/api/test_fuzz_inputs.py`` (bounded, seeded, on SQLite and PostgreSQL) and
``benchmarks/fuzz.py`` (the same fuzzer, longer). Each corrupted request starts from a valid body
of one write operation (studies, campaigns in both forms, controllers, missions, evaluations) or a
valid path/query of a read, and replaces ONE leaf (or one key of a settings-like object) with a
hostile value: integers at the edges of the column types (+-2^31, +-2^63, 2^64), NUL and other
control characters, lone surrogates, very long strings, NaN and Infinity as raw JSON tokens, deep
nesting, wrong types. The checks (:meth:`Fuzzer.check`) are independent of the code under test:

- no response is a server error (5xx);
- a 422 names the corrupted field (the field itself, or an ancestor that is validated whole, never
  a settings-like object for an error inside it, never ``body``) in a one-line message;
- a refused request (any 4xx) leaves the row count of every table unchanged.
"""

from __future__ import annotations

import copy
import json
import math
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any
from urllib.parse import quote

from fastapi.testclient import TestClient
from hypothesis import strategies as st
from sqlalchemy import func, select

from hushtune.names import GAIN_NAMES
from services.store.db import Store
from services.store.models import Base

API = "/api/v1"

STUDY: dict[str, Any] = {
    "name": "fuzz-study",
    "algorithm": "gwo",
    "settings": {"population": 4},
    "search_box": "bounded",
    "warm_start": {"controller": "manual-ziegler-nichols"},
    "mission": "training_composite",
    "turbulence": {
        "enabled": True,
        "seeding": "common",
        "settings": {"w20_knots": 15.0, "min_altitude_ft": 10.0},
    },
    "cost_weights": {"noise": 1.0},
    "budget": {"max_evaluations": 8, "max_active_seconds": 60.0},
    "seed": 7,
    "batch_size": 4,
    "failure_penalty": 1e6,
}
STUDY_WAYPOINTS = {
    **STUDY,
    "name": "fuzz-waypoints",
    "mission": [{"x": 1.0, "y": 2.0, "z": 5.0, "cruise_speed_m_s": 3.0}],
}
CAMPAIGN_CASES: dict[str, Any] = {
    "name": "fuzz-campaign",
    "description": "cases\tand\nlines",
    "cases": [1],
    "algorithms": ["gwo"],
    "mission": "training_composite",
    "budget": {"max_evaluations": 5},
    "seed": 3,
}
CAMPAIGN_STUDIES: dict[str, Any] = {"name": "fuzz-campaign-specs", "studies": [STUDY]}
CONTROLLER: dict[str, Any] = {"name": "fuzz-ctl", "description": "d", "gains": {n: 1.0 for n in GAIN_NAMES}}
MISSION: dict[str, Any] = {
    "name": "fuzz-mission",
    "description": "d",
    "waypoints": [{"x": 1.0, "y": 2.0, "z": 5.0, "cruise_speed_m_s": 3.0}],
}
EVALUATION: dict[str, Any] = {
    "mission": "unseen_test",
    "turbulence": {"enabled": True, "settings": {"w20_knots": 5.0}},
    "seeds": [0, 1],
    "cost_weights": {"noise": 1.0},
}

BODIES: dict[str, tuple[str, dict[str, Any]]] = {
    "study": (f"{API}/studies", STUDY),
    "study-waypoints": (f"{API}/studies", STUDY_WAYPOINTS),
    "campaign-cases": (f"{API}/campaigns", CAMPAIGN_CASES),
    "campaign-studies": (f"{API}/campaigns", CAMPAIGN_STUDIES),
    "controller": (f"{API}/controllers", CONTROLLER),
    "mission": (f"{API}/missions", MISSION),
    "evaluation": (f"{API}/controllers/1/evaluations", EVALUATION),
}
"""Valid bodies of every write operation (the manual controller, id 1, is seeded by the app)."""

# Objects whose keys are free (settings-like): an error inside one must name the key, not the object.
DICT_FIELDS = ("settings", "turbulence.settings", "cost_weights", "gains")

PARAMS: list[tuple[str, str, str, str]] = [
    # (method, url template with {v}, field, location)
    ("GET", f"{API}/studies/{{v}}", "study_id", "path"),
    ("GET", f"{API}/studies/{{v}}/trials", "study_id", "path"),
    ("GET", f"{API}/studies/{{v}}/best", "study_id", "path"),
    ("POST", f"{API}/studies/{{v}}/pause", "study_id", "path"),
    ("DELETE", f"{API}/studies/{{v}}", "study_id", "path"),
    ("GET", f"{API}/trials/{{v}}", "trial_id", "path"),
    ("GET", f"{API}/campaigns/{{v}}", "campaign_id", "path"),
    ("GET", f"{API}/campaigns/{{v}}/summary", "campaign_id", "path"),
    ("POST", f"{API}/campaigns/{{v}}/cancel", "campaign_id", "path"),
    ("GET", f"{API}/controllers/{{v}}", "controller_id", "path"),
    ("GET", f"{API}/controllers/{{v}}/evaluations", "controller_id", "path"),
    ("DELETE", f"{API}/controllers/{{v}}", "controller_id", "path"),
    ("GET", f"{API}/evaluations/{{v}}", "evaluation_id", "path"),
    ("GET", f"{API}/evaluations/1/trace?seed={{v}}", "seed", "query"),
    ("GET", f"{API}/evaluations/1/noise-map?seed={{v}}", "seed", "query"),
    ("GET", f"{API}/missions/{{v}}", "mission", "path"),
    ("GET", f"{API}/studies?campaign_id={{v}}", "campaign_id", "query"),
    ("GET", f"{API}/studies?owner_key_id={{v}}", "owner_key_id", "query"),
    ("GET", f"{API}/studies?offset={{v}}", "offset", "query"),
    ("GET", f"{API}/studies?limit={{v}}", "limit", "query"),
    ("GET", f"{API}/studies?algorithm={{v}}", "algorithm", "query"),
    ("GET", f"{API}/studies/1/trials?fields={{v}}", "fields", "query"),
    ("GET", f"{API}/studies/1/trials?offset={{v}}", "offset", "query"),
    ("GET", f"{API}/studies/1/convergence?points={{v}}", "points", "query"),
    ("GET", f"{API}/controllers?source={{v}}", "source", "query"),
    ("GET", f"{API}/missions?limit={{v}}", "limit", "query"),
]

_DEEP = "__fuzz_deep_nesting__"
_INDEX = re.compile(r"\.\d+")
_INT_EDGES = [
    2**31 - 1,
    2**31,
    -(2**31),
    -(2**31) - 1,
    2**63 - 1,
    2**63,
    -(2**63),
    2**64,
    -1,
    0,
    10**11,
    10**30,
]
_EVIL_CHARS = [
    "\x00",
    "\x01",
    "\x08",
    "\x1b",
    "\x1f",
    "\x7f",
    "\x85",
    "\x9f",
    "\ud800",
    "\udfff",
    "\t",
    "\n",
    "\r",
]
_PLAIN_CHARS = ["a", "Z", "0", "-", "_", ".", " ", "é", "✓", "😀", "/", "%", "'", '"', "\\"]


def _evil_text() -> st.SearchStrategy[str]:
    alphabet = st.sampled_from(_EVIL_CHARS + _PLAIN_CHARS)
    return st.one_of(
        st.text(alphabet, min_size=1, max_size=12).filter(lambda s: any(c in _EVIL_CHARS for c in s)),
        st.sampled_from([100, 101, 200, 201, 2001, 20_000]).map(lambda n: "x" * n),
        st.sampled_from(["", " ", "manual", "training_composite", "1", "99999999999", "NaN", "__proto__"]),
    )


def evil_values() -> st.SearchStrategy[Any]:
    """Hostile JSON values (``_DEEP`` marks a deeply nested array, spliced in as raw text)."""
    return st.one_of(
        st.sampled_from(_INT_EDGES),
        st.integers(min_value=-(2**70), max_value=2**70),
        st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, -0.0, 0.5, 1e-9]),
        _evil_text(),
        st.sampled_from([None, True, False, [], {}, [1, 2], {"a": 1}, [[[]]], _DEEP]),
    )


def values_like(original: Any) -> st.SearchStrategy[Any]:
    """Hostile values, mostly of the original's own type (an int field gets integer edges)."""
    if isinstance(original, bool):
        return evil_values()
    if isinstance(original, int):
        sizes = st.sampled_from([10**5, 10**9, 2**31, 2**63, 2**64, -1, 0, 1])
        return st.one_of(st.sampled_from(_INT_EDGES), sizes, evil_values())
    if isinstance(original, float):
        floats = st.floats(allow_nan=True, allow_infinity=True)
        return st.one_of(
            st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308]), floats, evil_values()
        )
    if isinstance(original, str):
        return st.one_of(_evil_text(), _evil_text(), evil_values())
    return evil_values()


def leaves(value: Any, prefix: str = "") -> Iterator[str]:
    """Dotted paths of every leaf of a JSON value (list items by index)."""
    items: Any = (
        value.items() if isinstance(value, dict) else enumerate(value) if isinstance(value, list) else None
    )
    if items is None:
        yield prefix
        return
    for k, v in items:
        yield from leaves(v, f"{prefix}.{k}" if prefix else str(k))


def containers(value: Any, prefix: str = "") -> Iterator[str]:
    """Dotted paths of the settings-like objects in a body (their keys can be corrupted too)."""
    if isinstance(value, dict):
        for k, v in value.items():
            path = f"{prefix}.{k}" if prefix else str(k)
            if isinstance(v, dict) and _dict_field(path) == path:
                yield path
            yield from containers(v, path)
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from containers(v, f"{prefix}.{i}" if prefix else str(i))


def _dict_field(path: str) -> str | None:
    """The settings-like object a path lies in (``studies.0.settings``), or None."""
    for name in DICT_FIELDS:
        m = re.match(rf"^((?:studies\.\d+\.)?{re.escape(name)})(\.|$)", path)
        if m:
            return m.group(1)
    return None


def _set(body: Any, path: str, value: Any) -> None:
    parts = path.split(".")
    node = body
    for p in parts[:-1]:
        node = node[int(p)] if isinstance(node, list) else node[p]
    last = parts[-1]
    if isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value


def _get(body: Any, path: str) -> Any:
    node = body
    for p in path.split("."):
        node = node[int(p)] if isinstance(node, list) else node[p]
    return node


def _to_json(body: Any, depth: int) -> bytes:
    """JSON text with NaN/Infinity as raw tokens and ``_DEEP`` replaced by ``depth`` nested arrays."""
    text = json.dumps(body, allow_nan=True)
    return text.replace(json.dumps(_DEEP), "[" * depth + "]" * depth).encode()


@dataclass
class Request:
    """One fuzzed request and the field it corrupted."""

    method: str
    url: str
    body: bytes | None
    field: str
    location: str
    key_corrupted: bool = False
    op: str = ""
    """The operation (``POST /api/v1/studies``, ``GET /api/v1/trials/{v}``), for grouping failures."""

    def short(self) -> str:
        body = (self.body or b"")[:300].decode(errors="replace")
        return f"{self.method} {self.url[:200]} field={self.field!r} body={body}"


@st.composite
def corrupted_body(draw: st.DrawFn) -> Request:
    """A valid write body with one leaf (or one key of a settings-like object) corrupted."""
    name = draw(st.sampled_from(sorted(BODIES)))
    url, base = BODIES[name]
    body = copy.deepcopy(base)
    depth = draw(st.sampled_from([64, 1000, 20_000]))
    spots = list(containers(body))
    if spots and draw(st.integers(0, 4)) == 0:
        where = draw(st.sampled_from(spots))
        key = draw(_evil_text())
        _get(body, where)[key] = draw(st.one_of(st.just(1.0), evil_values()))
        return Request("POST", url, _to_json(body, depth), where, "body", True, f"POST {url}")
    path = draw(st.sampled_from(list(leaves(body))))
    _set(body, path, draw(values_like(_get(body, path))))
    return Request("POST", url, _to_json(body, depth), path, "body", op=f"POST {url}")


@st.composite
def corrupted_param(draw: st.DrawFn) -> Request:
    """A read or transition with one path or query parameter corrupted."""
    method, template, name, location = draw(st.sampled_from(PARAMS))
    value = draw(
        st.one_of(st.sampled_from(_INT_EDGES), _evil_text(), st.sampled_from(["1e3", "1.5", "-0", "0x10"]))
    )
    text = str(value)
    if method == "DELETE" and _is_one(text):
        text = "2"  # never delete the seeded manual controller (id 1) that the base bodies refer to
    url = template.format(v=quote(text, safe="", errors="surrogatepass"))
    return Request(method, url, None, name, location, op=f"{method} {template}")


def _is_one(text: str) -> bool:
    try:
        return int(text.strip()) == 1
    except ValueError:
        return False


def requests() -> st.SearchStrategy[Request]:
    """Every kind of fuzzed request: bodies three times as often as parameters."""
    return st.one_of(corrupted_body(), corrupted_body(), corrupted_body(), corrupted_param())


def row_counts(store: Store) -> dict[str, int]:
    """Rows of every table (``services.store.models``), read in one statement."""
    tables = list(Base.metadata.tables.items())
    stmt = select(*(select(func.count()).select_from(t).scalar_subquery().label(name) for name, t in tables))
    with store.transaction() as s:
        row = s.execute(stmt).one()
    return {name: int(row[i]) for i, (name, _) in enumerate(tables)}


# The sweep: every field of every body with the edges of its own type, every settings-like object
# with hostile keys, every parameter with out-of-range ids and unstorable strings.
SWEEP_VALUES: dict[type, list[Any]] = {
    int: [2**63, 10**9, -(2**31) - 1, "a\x00b"],
    float: [math.nan, math.inf, "1"],
    str: ["a\x00b", "b\ud800", "x" * 201, 7],
    bool: [2, None],
}
SWEEP_KEYS = ["k\x00", "k\n", "\ud800", "k" * 65]
SWEEP_PARAMS = [2**31, 2**63, "a\x00b", "\ud800"]
# The second study body differs from the first in its mission only; sweep just that part of it.
_SWEEP_ONLY = {"study-waypoints": "mission"}


def sweep() -> Iterator[Request]:
    """Every corruption of the sweep, in a fixed order."""
    for name in sorted(BODIES):
        url, base = BODIES[name]
        for path in leaves(base):
            if name in _SWEEP_ONLY and not path.startswith(_SWEEP_ONLY[name]):
                continue
            original = _get(base, path)
            for value in SWEEP_VALUES[type(original)]:
                body = copy.deepcopy(base)
                _set(body, path, value)
                yield Request("POST", url, _to_json(body, 20_000), path, "body", op=f"POST {url}")
        for where in containers(base):
            for key in SWEEP_KEYS:
                body = copy.deepcopy(base)
                _get(body, where)[key] = 1.0
                yield Request("POST", url, _to_json(body, 0), where, "body", True, f"POST {url}")
    for method, template, param, location in PARAMS:
        for value in SWEEP_PARAMS:
            url = template.format(v=quote(str(value), safe="", errors="surrogatepass"))
            yield Request(method, url, None, param, location, op=f"{method} {template}")


def names_field(reported: str, corrupted: str, *, key_corrupted: bool = False) -> bool:
    """Whether a 422's ``field`` names the corrupted one (see the module docstring)."""
    if not reported or reported == "body":
        return False
    if key_corrupted:  # the key is part of the path; any field inside the object names it
        return reported == corrupted or reported.startswith(corrupted + ".")
    if not (corrupted == reported or corrupted.startswith(reported + ".")):
        return False
    inside = _dict_field(corrupted)
    # An error inside a settings-like object names its key: `settings.population`, not `settings`.
    return inside is None or inside == corrupted or len(reported) > len(inside)


@dataclass
class Fuzzer:
    """Sends fuzzed requests to an app and checks every answer (see the module docstring)."""

    client: TestClient
    store: Store
    headers: dict[str, str]
    sent: int = 0
    failures: list[str] = field(default_factory=list)
    server_errors: set[str] = field(default_factory=set)
    """Classes of the server errors seen: ``<operation> <corrupted field>``."""

    def send(self, req: Request) -> Any:
        before = row_counts(self.store)
        headers = (
            {**self.headers, "Content-Type": "application/json"} if req.body is not None else self.headers
        )
        response = self.client.request(req.method, req.url, content=req.body, headers=headers)
        self.sent += 1
        self.check(req, response, before)
        return response

    def check(self, req: Request, response: Any, before: dict[str, int]) -> None:
        status = response.status_code
        problems = []
        if status >= 500:
            problems.append(f"server error {status}: {response.text[:300]}")
            self.server_errors.add(f"{req.op} {_INDEX.sub('.N', req.field)}")
        elif status >= 400:
            after = row_counts(self.store)
            if after != before:
                changed = {k: (before[k], after[k]) for k in after if after[k] != before[k]}
                problems.append(f"refused with {status} but rows changed: {changed}")
            if status == 422:
                err = response.json()["error"]
                fields = [f["field"] for f in err["fields"]]
                if not any(names_field(f, req.field, key_corrupted=req.key_corrupted) for f in fields):
                    problems.append(f"422 names {fields}, not {req.field!r}: {err['message'][:200]}")
                if "\n" in err["message"]:
                    problems.append(f"multi-line message: {err['message'][:300]!r}")
        if problems:
            self.failures.append(f"{req.short()}\n    " + "\n    ".join(problems))


def run_stateful(
    client: TestClient,
    store: Store,
    headers: dict[str, str],
    *,
    max_examples: int,
    steps: int,
    reset: Callable[[], None],
) -> tuple[int, list[str]]:
    """Schemathesis stateful runs (links inferred from the schema and ``Location`` headers).

    Each scenario starts from a reset database (``reset``), so that the run is reproducible.
    Returns the number of requests sent and the failures (server errors, rows written by a
    refused request, responses outside the schema).
    """
    import schemathesis
    from hypothesis import HealthCheck
    from hypothesis import settings as hsettings
    from schemathesis.checks import not_a_server_error

    schema = schemathesis.openapi.from_asgi("/openapi.json", client.app).exclude(path_regex=r".*/events$")
    machine = schema.as_state_machine()
    sent = [0]
    failures: list[str] = []

    class Machine(machine):  # type: ignore[misc, valid-type]
        def setup(self) -> None:
            reset()

        def get_call_kwargs(self, case: Any) -> dict[str, Any]:
            return {"headers": headers}

        def before_call(self, case: Any) -> None:
            self._before = row_counts(store)

        def after_call(self, response: Any, case: Any) -> None:
            sent[0] += 1
            if 400 <= response.status_code < 500 and row_counts(store) != self._before:
                failures.append(
                    f"{case.method} {case.formatted_path}: {response.status_code} but rows changed"
                )

        def validate_response(
            self, response: Any, case: Any, additional_checks: Any = None, **kw: Any
        ) -> None:
            try:
                case.validate_response(response, checks=[not_a_server_error])
            except Exception as exc:  # collect, so that one run reports every server error
                failures.append(f"{case.method} {case.formatted_path}: {str(exc)[:400]}")

    # derandomize: the state machine's own fixed seed (a state machine takes no @seed), so the run
    # is reproducible; the reset before each scenario makes the responses reproducible too.
    Machine.run(
        settings=hsettings(
            max_examples=max_examples,
            stateful_step_count=steps,
            deadline=None,
            database=None,
            derandomize=True,
            suppress_health_check=list(HealthCheck),
        )
    )
    return sent[0], failures


def reset_database(store: Store) -> None:
    """Delete every row but the API keys, restart the ids, and seed the packaged rows again."""
    from sqlalchemy import delete, text

    from services.catalog import seed

    tables = [t for name, t in Base.metadata.tables.items() if name != "api_keys"]
    with store.transaction(write=True) as s:
        if store.sqlite:
            for table in reversed(Base.metadata.sorted_tables):
                if table.name != "api_keys":
                    s.execute(delete(table))
        else:
            s.execute(text(f"TRUNCATE {', '.join(t.name for t in tables)} RESTART IDENTITY CASCADE"))
    seed(store)
