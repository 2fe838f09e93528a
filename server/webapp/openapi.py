"""The API's description (/openapi.json, in development) as the app answers: every
refusal is ``{"detail": "one sentence"}`` (server/webapp/error_pages.py), whatever its
code, where FastAPI's default describes a 422 as a list of error objects and lists
no other refusal."""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI

REFUSAL = "Refusal"
REFUSAL_SCHEMA = {
    "title": REFUSAL,
    "type": "object",
    "required": ["detail"],
    "properties": {"detail": {"type": "string", "title": "Why, in one sentence"}},
}
REFUSALS = "4XX"
REFUSALS_DESCRIPTION = (
    "Refused, and nothing changed: a body that cannot be read (400), not logged in (401),"
    " not allowed (403), no such link or row (404), out of turn (409), too large (413),"
    " a value not taken (422), too many requests (429). `detail` says why."
)
METHODS = ("get", "put", "post", "delete", "patch")


def describe_refusals(app: FastAPI) -> None:
    """Have ``app`` describe its refusals as it answers them."""

    default = app.openapi

    def document() -> dict[str, Any]:
        if app.openapi_schema is None:  # FastAPI's own (it caches it there), then described once
            app.openapi_schema = refusals_described(default())
        return app.openapi_schema

    app.openapi = document  # type: ignore[method-assign]  # FastAPI's documented way to change it


def refusals_described(document: dict[str, Any]) -> dict[str, Any]:
    """``document`` with every operation's refusals in the app's one shape."""
    schemas = document.setdefault("components", {}).setdefault("schemas", {})
    schemas.pop("ValidationError", None)
    schemas.pop("HTTPValidationError", None)
    schemas[REFUSAL] = REFUSAL_SCHEMA
    body = {"application/json": {"schema": {"$ref": f"#/components/schemas/{REFUSAL}"}}}
    for path in document.get("paths", {}).values():
        for method in METHODS:
            operation = path.get(method)
            if operation is None:
                continue
            responses = operation.setdefault("responses", {})
            for code, answer in responses.items():
                if str(code).startswith("4"):
                    answer["content"] = body
            responses.setdefault(REFUSALS, {"description": REFUSALS_DESCRIPTION, "content": body})
    return document
