"""Fuzzing the JSON APIs from the app's own OpenAPI document (schemathesis), in process:
the cases are schemathesis's, sent through Starlette's TestClient, and each answer is
held to what the API promises (no 5xx, documented codes and schemas, a clear ``detail``
for every refusal)."""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Iterable
from typing import Any

import httpx2
import pytest
import schemathesis
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, Phase, settings
from hypothesis import strategies as st
from schemathesis import Case, GenerationMode
from schemathesis.checks import CheckFunction, not_a_server_error
from schemathesis.core import NotSet
from schemathesis.schemas import APIOperation, BaseSchema
from schemathesis.specs.openapi.checks import (
    content_type_conformance,
    response_schema_conformance,
    status_code_conformance,
)

MAX_DETAIL_CHARS = 500
"""A refusal's ``detail`` is one short sentence or a few field problems (at most 5 of
them: server/webapp/messages.py MAX_PROBLEMS); the longest seen was about 300 characters."""


def fuzz_settings(examples: int) -> settings:
    """Bounded runs: ``examples`` cases, no deadline (a case may start a simulation), no
    example database written into the repository, and no shrinking (a failing case is
    reported as drawn, so that a failure does not cost minutes). The draws follow the
    test profile (tests/conftest.py: the same every run in CI)."""
    return settings(
        max_examples=examples,
        deadline=None,
        database=None,
        phases=(Phase.explicit, Phase.generate),
        suppress_health_check=(
            HealthCheck.too_slow,
            HealthCheck.function_scoped_fixture,
            HealthCheck.filter_too_much,
            HealthCheck.data_too_large,
        ),
    )


def api_schema(client: TestClient, path_regex: str) -> BaseSchema:
    """The operations of the app's OpenAPI document (as the app serves it) whose path
    matches ``path_regex``."""
    response = client.get("/openapi.json")
    assert response.status_code == 200, "the API is described in development (server/webapp/app.py)"
    return schemathesis.openapi.from_dict(response.json()).include(path_regex=path_regex)


def operations(schema: BaseSchema) -> list[APIOperation]:
    return [result.ok() for result in schema.get_all_operations()]  # type: ignore[union-attr]


def cases(operation: APIOperation, path_parameters: dict[str, Any] | None = None) -> st.SearchStrategy[Case]:
    """Cases of ``operation``, valid by its schema and not, with ``path_parameters`` fixed
    (the others drawn)."""
    return st.one_of(
        [
            operation.as_strategy(mode, path_parameters=path_parameters)
            for mode in (GenerationMode.POSITIVE, GenerationMode.NEGATIVE)
        ]
    )


def send(
    client: TestClient,
    case: Case,
    *,
    path: str | None = None,
    content: bytes | None = None,
    headers: dict[str, str] | None = None,
) -> httpx2.Response:
    """Send ``case`` (at ``path`` instead of its own, with ``content`` instead of its body,
    if given) as JSON, with ``headers`` added."""
    sent_headers = {str(name): str(value) for name, value in (case.headers or {}).items()}
    if content is None and not isinstance(case.body, NotSet):
        content = case.body if isinstance(case.body, bytes) else json.dumps(case.body).encode()
    if content is not None:
        sent_headers.setdefault("content-type", "application/json")
    return client.request(
        case.method,
        path or case.formatted_path,
        params=case.query or None,
        headers={**sent_headers, **(headers or {})},
        content=content,
    )


def check_answer(case: Case, response: httpx2.Response) -> None:
    """No 5xx; the content type, the code and the body as documented (every refusal is
    ``{"detail": "..."}``: server/webapp/openapi.py), the detail in one short line (the
    API's error shape: server/webapp/error_pages.py). A failure says what was sent."""
    checks: list[CheckFunction] = [
        not_a_server_error,
        content_type_conformance,
        status_code_conformance,
        response_schema_conformance,
    ]
    try:
        case.validate_response(response, checks=checks)
        if 400 <= response.status_code < 500:
            assert_clear_refusal(response)
    except BaseException as failure:
        request = response.request
        failure.add_note(f"sent: {request.method} {request.url} {request.content[:300]!r}")
        raise


def assert_clear_refusal(response: httpx2.Response) -> None:
    """A 4xx whose JSON body says, in one short line, what was wrong."""
    assert 400 <= response.status_code < 500, (response.status_code, response.text[:300])
    body = response.json()
    assert set(body) == {"detail"}, body
    detail = body["detail"]
    assert isinstance(detail, str), body
    assert detail.strip(), "an empty detail says nothing"
    assert "\n" not in detail, detail
    assert len(detail) <= MAX_DETAIL_CHARS, detail
    assert "Traceback" not in detail


def json_values() -> st.SearchStrategy[Any]:
    """Any JSON value, NaN and the infinities included (Python's JSON reads them), numbers
    far outside any range, long strings, control characters and lone surrogates."""
    leaves = st.one_of(
        st.none(),
        st.booleans(),
        st.integers(min_value=-(10**30), max_value=10**30),
        st.floats(),
        st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -0.0, 2**63, 2**64]),
        st.text(max_size=16),
        st.sampled_from(["\x00", "\ud800", "\u202e", "x" * 5000, "System A", "KeyM"]),
    )
    return st.recursive(
        leaves,
        lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
        max_leaves=12,
    )


def raw_bodies(objects: Iterable[dict[str, Any]]) -> st.SearchStrategy[bytes]:
    """Bodies as sent: each of ``objects`` as it is and with a field set to any JSON
    value, any JSON value, deep nesting, and bytes that are not JSON (or not UTF-8)."""
    shaped = list(objects)
    fields = sorted({name for body in shaped for name in body}) or ["x"]
    mutated = st.builds(
        lambda body, name, value: {**body, name: value},
        st.sampled_from(shaped),
        st.sampled_from(fields) | st.text(max_size=8),
        json_values(),
    )
    nested = st.integers(min_value=1, max_value=5000).map(lambda depth: "[" * depth + "]" * depth)
    as_json = st.one_of(st.sampled_from(shaped), mutated, json_values()).map(
        lambda value: json.dumps(value, allow_nan=True)
    )
    return st.one_of(as_json.map(str.encode), nested.map(str.encode), st.binary(max_size=64))


def assert_quiet_log(caplog: pytest.LogCaptureFixture, capfd: pytest.CaptureFixture[str]) -> None:
    """Nothing logged at ERROR or above and no traceback, in the app's log records or
    on the process's output (a session's process writes there)."""
    errors = [record for record in caplog.records if record.levelno >= logging.ERROR]
    assert not errors, [record.getMessage() for record in errors]
    assert "Traceback" not in caplog.text
    output = capfd.readouterr()
    assert "Traceback" not in output.err + output.out, output.err[-2000:]
