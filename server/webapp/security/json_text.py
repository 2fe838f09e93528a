"""JSON bodies read as text: a string in one (a value or a key) with a lone surrogate
(U+D800-U+DFFF unpaired, sent as the escape ``\\ud800`` or as its three bytes) is
refused with 422 before the route runs, so nothing changes. Python's json module takes
one, but it is no character: UTF-8 cannot encode it, so SQLite and PostgreSQL fail on
it at the commit (a 500 and a reset connection), and so would an answer that quoted
it. Every admin route reads its body this way (``admin_router``); the participant API
refuses the same through pydantic's JSON parser. A character beyond U+FFFF written as
a pair of escapes (``\\ud83e\\udd16``, 🤖) is one character and is taken."""

from __future__ import annotations

from collections.abc import Callable, Coroutine
from typing import Any

from fastapi import HTTPException, Request, Response, status
from fastapi.routing import APIRoute

Path = tuple[str | int, ...]


def _has_surrogate(text: str) -> bool:
    return any("\ud800" <= character <= "\udfff" for character in text)


def lone_surrogate_at(value: Any, path: Path = ()) -> Path | None:
    """Where in parsed JSON ``value`` a string has a lone surrogate (the path to that
    string, or to the object one of whose keys has one); None if nowhere."""
    if isinstance(value, str):
        return path if _has_surrogate(value) else None
    if isinstance(value, dict):
        if any(_has_surrogate(key) for key in value):
            return path
        items: Any = value.items()
    elif isinstance(value, list):
        items = enumerate(value)
    else:
        return None
    for key, item in items:
        found = lone_surrogate_at(item, (*path, key))
        if found is not None:
            return found
    return None


NOT_TEXT = (
    "has a lone surrogate (U+D800 to U+DFFF not in a pair), which is no character: "
    "JSON strings must be Unicode text (a character beyond U+FFFF may be written as a "
    "pair of \\u escapes, high then low)"
)


class TextJsonRequest(Request):
    """A request whose JSON body is refused (422, its place said, never the text) when
    a string in it has a lone surrogate."""

    async def json(self) -> Any:
        parsed = await super().json()
        found = lone_surrogate_at(parsed)
        if found is not None:
            where = ".".join(str(part) for part in ("body", *found))
            raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, f"{where}: {NOT_TEXT}")
        return parsed


class TextJsonRoute(APIRoute):
    """A route that reads its JSON body as a :class:`TextJsonRequest`."""

    def get_route_handler(self) -> Callable[[Request], Coroutine[Any, Any, Response]]:
        handler = super().get_route_handler()

        async def read_as_text(request: Request) -> Response:
            return await handler(TextJsonRequest(request.scope, request.receive))

        return read_as_text
