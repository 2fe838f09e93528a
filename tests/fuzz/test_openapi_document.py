"""The OpenAPI document (/openapi.json, development only) describes the refusals the API
answers: each one's code is listed for its operation, itself or in the document's 4XX,
and its body, ``{"detail": "one line"}`` (server/webapp/error_pages.py), is the
documented schema (server/webapp/openapi.py). FastAPI's default described a 422 as a
list of error objects and no other refusal: a body that is not UTF-8 or nested deeper
than Python's recursion limit (FastAPI's own 400), one over ``max_body_bytes`` (413), an
unknown study (404). On SQLite only (tests/databases.py ``ON_SQLITE``)."""

from __future__ import annotations

import pytest

from tests.databases import ON_SQLITE
from tests.fuzz.conftest import Lab
from tests.fuzz.fuzzing import assert_clear_refusal

pytestmark = ON_SQLITE

REFUSALS = [
    ("POST", "/api/p/{token}/steps/{key}", "about-you", b'{"age": "old"}', 422),
    ("POST", "/api/p/{token}/steps/{key}", "about-you", b'{"age": "\xff"}', 400),
    ("POST", "/api/p/{token}/steps/{key}", "about-you", b"[" * 5000 + b"]" * 5000, 400),
    ("POST", "/api/p/{token}/steps/{key}", "about-you", b'{"gender": "' + b"x" * 20000 + b'"}', 413),
    ("GET", "/api/admin/studies/{study_id}/participants", None, None, 404),
]
"""(method, path template, step key, body, the code the app answers)."""


def _ref(schema: dict, document: dict) -> dict:
    while "$ref" in schema:
        schema = document["components"]["schemas"][schema["$ref"].rsplit("/", 1)[-1]]
    return schema


@pytest.mark.parametrize(("method", "template", "key", "content", "code"), REFUSALS)
def test_each_refusal_is_documented_with_its_code_and_shape(
    shared_admin_client, shared_lab: Lab, method, template, key, content, code
):
    document = shared_admin_client.get("/openapi.json").json()
    names = {"token": shared_lab.people["about-you"].token, "key": key, "study_id": 999}
    headers = {"content-type": "application/json"}
    response = shared_admin_client.request(method, template.format(**names), content=content, headers=headers)
    assert response.status_code == code, response.text
    assert_clear_refusal(response)
    documented = document["paths"][template][method.lower()]["responses"]
    listed = str(code) if str(code) in documented else f"{str(code)[0]}XX"
    assert listed in documented, f"{code} is not listed: {sorted(documented)}"
    schema = _ref(documented[listed]["content"]["application/json"]["schema"], document)
    assert _ref(schema["properties"]["detail"], document).get("type") == "string", schema
