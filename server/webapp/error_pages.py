"""Errors as their asker can read them: JSON under /api, a page in words for people
everywhere else; every validation error in one short line that never echoes the
input; and request bodies capped (413) before anything reads them whole.

Under a participant's link (/p/…) the page is the participant's: the study's
calm layout, blind (nothing names a system, the app or the sandbox, and no link
leads there). A 3D view's pane (/viewer/…, which a study trial's page shows: its
session gone, say) and, with the sandbox off, every other page are neutral: no
header, name or link of the sandbox. Under /admin it is the experimenters' layout; a request there without
a login is sent to the login page (303), or answered 401 under /api/admin."""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from typing import Any
from urllib.parse import urlencode, urlsplit

import sqlalchemy as sa
from fastapi import FastAPI, Request, status
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, RedirectResponse, Response
from fastapi.templating import Jinja2Templates
from starlette.exceptions import HTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from server.webapp.messages import describe_errors
from server.webapp.security import LoginRequiredError, admin_templates
from server.webapp.security.cookies import ADMIN_COOKIE, LOGIN_PATH
from server.webapp.security.guard import cookie_login
from server.webapp.security.next_page import ADMIN_HOME, local_admin_page
from web import TEMPLATES_DIR

API_PREFIX = "/api/"
PARTICIPANT_PREFIX = "/p/"
ADMIN_PREFIX = "/admin"
VIEW_PREFIX = "/viewer/"
"""A 3D view's pane (server/webapp/routes/viewer.py): a study trial's page shows it too."""
LOGIN_FIRST = "Log in first: this needs an experimenter's login (the page /admin/login)."
templates = Jinja2Templates(directory=TEMPLATES_DIR)

HEADINGS = {
    status.HTTP_400_BAD_REQUEST: "That request could not be read",
    status.HTTP_403_FORBIDDEN: "Not open to everyone",
    status.HTTP_404_NOT_FOUND: "Not found",
    status.HTTP_405_METHOD_NOT_ALLOWED: "Not found",
    status.HTTP_410_GONE: "This session has ended",
    status.HTTP_413_CONTENT_TOO_LARGE: "Too much data",
    status.HTTP_422_UNPROCESSABLE_CONTENT: "That choice could not be used",
    status.HTTP_429_TOO_MANY_REQUESTS: "Too many at once",
    status.HTTP_500_INTERNAL_SERVER_ERROR: "Something went wrong",
    status.HTTP_503_SERVICE_UNAVAILABLE: "The server is busy",
}
ADVICE = {
    status.HTTP_410_GONE: "To drive again, start a new session.",
    status.HTTP_503_SERVICE_UNAVAILABLE: "Nothing is wrong on your side: a place frees up as a session ends.",
}
PARTICIPANT_ADVICE = {
    status.HTTP_404_NOT_FOUND: "Check that you copied the whole link, or ask the experimenter for it.",
    status.HTTP_503_SERVICE_UNAVAILABLE: "Nothing is wrong on your side: please try again in a few minutes.",
}
PLAIN_WORDS = {  # Starlette's own details, for the routes it answers itself
    "Not Found": "There is no page at this address.",
    "Method Not Allowed": "There is no page at this address.",
}


def error_response(request: Request, status_code: int, detail: str) -> Response:
    """JSON ``{"detail"}`` for the API, an HTML page for everything else."""
    if request.url.path.startswith(API_PREFIX):
        return JSONResponse({"detail": detail}, status_code=status_code)
    if request.url.path.startswith(PARTICIPANT_PREFIX):
        return _participant_page(request, status_code, detail)
    if request.url.path == ADMIN_PREFIX or request.url.path.startswith(ADMIN_PREFIX + "/"):
        return _admin_page(request, status_code, detail)
    neutral = not request.app.state.settings.sandbox or request.url.path.startswith(VIEW_PREFIX)
    context = {
        "heading": HEADINGS.get(status_code, "Something went wrong"),
        "message": PLAIN_WORDS.get(detail, detail),
        "advice": None if neutral or detail == DATABASE_AWAY else ADVICE.get(status_code),
        "neutral": neutral,
    }
    return templates.TemplateResponse(request, "error.html", context, status_code=status_code)


def _participant_page(request: Request, status_code: int, detail: str) -> Response:
    context = {
        "heading": HEADINGS.get(status_code, "Something went wrong"),
        "message": PLAIN_WORDS.get(detail, detail),
        "advice": PARTICIPANT_ADVICE.get(status_code),
    }
    return templates.TemplateResponse(request, "participant/error.html", context, status_code=status_code)


ADMIN_HEADINGS = {**HEADINGS, status.HTTP_403_FORBIDDEN: "Refused"}


def _admin_page(request: Request, status_code: int, detail: str) -> Response:
    """The admin layout; with its navigation when the request has a login, even one the
    guard never saw (a body refused before any route, a page that does not exist)."""
    if getattr(request.state, "admin_login", None) is None:
        login = cookie_login(request)
        if login is not None:
            request.state.admin_login = login
    context = {
        "heading": ADMIN_HEADINGS.get(status_code, "Something went wrong"),
        "message": PLAIN_WORDS.get(detail, detail),
        "advice": None if detail == DATABASE_AWAY else ADVICE.get(status_code),
    }
    return admin_templates.TemplateResponse(request, "admin/error.html", context, status_code=status_code)


async def _login_required(request: Request, error: LoginRequiredError) -> Response:
    """A page goes to the login page, which comes back after: to the same page for a GET,
    to the page the form was on for a POST (which was not done: the login page says so,
    as it says when a login has ended). The API answers 401."""
    if request.url.path.startswith(API_PREFIX):
        return JSONResponse({"detail": LOGIN_FIRST}, status_code=status.HTTP_401_UNAUTHORIZED)
    if request.method == "GET":
        back = request.url.path + (f"?{request.url.query}" if request.url.query else "")
        notice = "ended" if request.cookies.get(ADMIN_COOKIE) else None
    else:
        back, notice = _form_page(request), "not-done"
    query = {"next": local_admin_page(back)} | ({"notice": notice} if notice else {})
    return RedirectResponse(f"{LOGIN_PATH}?{urlencode(query, safe='/')}", status.HTTP_303_SEE_OTHER)


def _form_page(request: Request) -> str:
    """The page a form was sent from (its Referer, if it is a page of this server)."""
    referer = urlsplit(request.headers.get("referer", ""))
    if referer.netloc != request.url.netloc:
        return ADMIN_HOME
    return referer.path + (f"?{referer.query}" if referer.query else "")


async def _http_error(request: Request, error: HTTPException) -> Response:
    response = error_response(request, error.status_code, str(error.detail))
    if error.headers:
        response.headers.update(error.headers)
    return response


async def _validation_error(request: Request, error: RequestValidationError) -> Response:
    errors: Sequence[Mapping[str, Any]] = error.errors()
    if request.url.path.startswith(API_PREFIX):
        detail = describe_errors(errors, whole="request")
    else:  # a form's fields by their names, without where in the request they came
        where = "address" if all(e["loc"][:1] == ("path",) for e in errors) else "form"
        errors = [{**e, "loc": e["loc"][1:]} for e in errors]
        detail = f"Please check the {where}: {describe_errors(errors, whole=where)}."
    return error_response(request, status.HTTP_422_UNPROCESSABLE_CONTENT, detail)


SERVER_FAULT = "Something went wrong on the server. It has been noted; please try again."
DATABASE_AWAY = "The study's database is not answering just now. Please try again in a moment."
AGAIN_AFTER_S = 5
"""The Retry-After of a database away: a PostgreSQL server restarts in a few seconds."""
CONNECTION_STATES = ("57P01", "57P02", "57P03")
"""SQLSTATEs of a server shutting down or starting (admin shutdown, crash shutdown,
cannot connect now); class 08 is every connection exception."""
log = logging.getLogger(__name__)


def database_away(error: sa.exc.DBAPIError) -> bool:
    """Whether ``error`` says the database cannot be reached (stopped, restarting, its
    connection cut, SQLite's file locked past its wait), not that it refused the
    statement (a missing table, a full disk, a deadlock: bugs or faults, 500s)."""
    if isinstance(error, sa.exc.InterfaceError) or error.connection_invalidated:
        return True
    state = getattr(error.orig, "sqlstate", None)  # psycopg's
    if state is not None:
        return str(state).startswith("08") or state in CONNECTION_STATES
    said = str(error.orig).lower()
    return "connection" in said or "database is locked" in said


async def _database_error(request: Request, error: Exception) -> Response:
    """A database that cannot be reached is a passing outage, not a bug: the asker is
    told to try again (503, Retry-After), and the log says so in one line, naming the
    route (not the address, which may hold a participant's token) and the driver's
    error (not the statement's parameters). Any other database error is the server's
    fault: it goes on to the 500 page, its traceback to the log."""
    assert isinstance(error, sa.exc.DBAPIError)
    if not database_away(error):
        raise error
    route = getattr(request.scope.get("route"), "path", "?")
    first_line = (str(error.orig).strip().splitlines() or ["?"])[0]
    log.warning(
        "%s %s: the database is not answering (%s: %s)",
        request.method,
        route,
        type(error.orig).__name__,
        first_line,
    )
    response = error_response(request, status.HTTP_503_SERVICE_UNAVAILABLE, DATABASE_AWAY)
    response.headers["Retry-After"] = str(AGAIN_AFTER_S)
    return response


async def _server_error(request: Request, error: Exception) -> Response:
    """A bug: the page says so in words (the traceback still goes to the log)."""
    return error_response(request, status.HTTP_500_INTERNAL_SERVER_ERROR, SERVER_FAULT)


def too_large(max_bytes: int) -> str:
    return f"The request is larger than the {max_bytes} bytes this server takes."


class BodyLimit:
    """Refuse request bodies over ``max_bytes`` (413): at once when the request says
    its length, and while it streams when it does not."""

    def __init__(self, app: ASGIApp, max_bytes: int) -> None:
        self.app, self.max_bytes = app, max_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        declared = dict(scope["headers"]).get(b"content-length")
        if declared is not None and (not declared.isdigit() or int(declared) > self.max_bytes):
            response = error_response(
                Request(scope), status.HTTP_413_CONTENT_TOO_LARGE, too_large(self.max_bytes)
            )
            await response(scope, receive, send)
            return
        received = 0

        async def counted() -> Message:
            nonlocal received
            message = await receive()
            received += len(message.get("body", b""))
            if received > self.max_bytes:  # inside the route: its error handler answers
                raise HTTPException(status.HTTP_413_CONTENT_TOO_LARGE, too_large(self.max_bytes))
            return message

        await self.app(scope, counted, send)


def install(app: FastAPI, max_body_bytes: int) -> None:
    app.exception_handler(HTTPException)(_http_error)
    app.exception_handler(LoginRequiredError)(_login_required)
    app.exception_handler(RequestValidationError)(_validation_error)
    app.exception_handler(sa.exc.OperationalError)(_database_error)
    app.exception_handler(sa.exc.InterfaceError)(_database_error)
    app.exception_handler(Exception)(_server_error)
    app.add_middleware(BodyLimit, max_bytes=max_body_bytes)
