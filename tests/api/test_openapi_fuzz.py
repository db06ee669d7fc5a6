"""A bounded property-based fuzz of the OpenAPI schema (schemathesis): no 500, no schema violation.

Every operation except the event stream (which stays open while a study runs) gets generated
requests, valid (positive) and invalid (negative), against a database holding one study with
trials, sent with a key that has every scope. Each response must be documented for its operation,
match its schema and media type, and never be a server error. Fixed seed and small budgets keep
the run reproducible and inside the suite's time.
"""

from __future__ import annotations

import pytest
import schemathesis
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, seed, settings
from hypothesis.errors import Unsatisfiable
from schemathesis import GenerationMode
from schemathesis.checks import (
    content_type_conformance,
    not_a_server_error,
    response_schema_conformance,
    status_code_conformance,
)

from tests.api.conftest import MINIMAL_SPEC, Keys
from tests.api.helpers import add_trials

CHECKS = [not_a_server_error, response_schema_conformance, status_code_conformance, content_type_conformance]
EXAMPLES = {GenerationMode.POSITIVE: 8, GenerationMode.NEGATIVE: 5}


@pytest.mark.slow
@pytest.mark.parametrize(
    "mode", [GenerationMode.POSITIVE, GenerationMode.NEGATIVE], ids=["positive", "negative"]
)
def test_schema_fuzz(client: TestClient, keys: Keys, mode: GenerationMode) -> None:
    sid = client.post("/api/v1/studies", json=MINIMAL_SPEC, headers=keys.owner).json()["id"]
    add_trials(client.app.state.store, sid, [5.0, 3.0, 4.0, None])
    schema = schemathesis.openapi.from_asgi("/openapi.json", client.app).exclude(path_regex=r".*/events$")
    failures: list[str] = []
    n_ops = 0
    for result in schema.get_all_operations():
        operation = result.ok()
        n_ops += 1

        @seed(1234)
        @settings(
            max_examples=EXAMPLES[mode],
            deadline=None,
            database=None,
            suppress_health_check=list(HealthCheck),
        )
        @given(case=operation.as_strategy(generation_mode=mode))
        def run(case) -> None:
            case.call_and_validate(headers=keys.admin, checks=CHECKS)

        try:
            run()
        except Unsatisfiable:
            continue  # no invalid input exists for an operation without parameters (e.g. /health)
        except Exception as exc:
            failures.append(f"{operation.label}: {str(exc)[:600]}")
    assert n_ops >= 20
    assert not failures, "\n\n".join(failures)
