"""The guard of every admin route: a logged-in, enabled experimenter, and on every
state-changing request this login's CSRF token.

``admin_router`` puts both on each route it holds, websockets included (FastAPI runs a
router's dependencies on its websocket routes; they take an ``HTTPConnection``, which
is both). Without a login, a page answers 303 to the login page, ``/api/admin`` 401
JSON (error_pages.py answers :class:`LoginRequiredError`) and a websocket handshake is
refused (closed with 1008 before it is accepted). Its routes read JSON bodies as text:
a lone surrogate in one is refused with 422 before the route runs (json_text.py).
"""

from __future__ import annotations

import hmac
from typing import Annotated, Any

from fastapi import APIRouter, Depends, HTTPException, WebSocketException, status
from sqlmodel import Session
from starlette.requests import HTTPConnection, Request

from server.webapp.security.cookies import ADMIN_COOKIE
from server.webapp.security.json_text import TextJsonRoute
from study.accounts.login_sessions import Login, login_of
from study.storage.tables import Experimenter

CSRF_HEADER = "X-CSRF-Token"
CSRF_FIELD = "csrf_token"
SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})
CSRF_REFUSED = (
    "This request does not carry this login's CSRF token (the X-CSRF-Token header or the"
    " csrf_token field): reload the page and try again."
)
WEBSOCKET_REFUSED = "log in to the admin pages first (from this site)"


class LoginRequiredError(Exception):
    """No valid login: error_pages.py answers 303 to the login page, or 401 under /api."""


def cookie_login(connection: HTTPConnection) -> Login | None:
    """The valid login the request's admin cookie names, if any. Its rows are loaded and
    detached (the lookup's own database session is closed)."""
    secret = connection.cookies.get(ADMIN_COOKIE)
    if not secret:
        return None
    with Session(connection.app.state.engine, expire_on_commit=False) as session:
        return login_of(session, secret)


PAGE_SCHEME_OF_SOCKET = {"ws": "http", "wss": "https", "http": "http", "https": "https"}
"""The scheme of the pages whose origin a connection's own is (a socket over wss is
this site's when opened by a page over https; behind a proxy, uvicorn takes the
scheme from X-Forwarded-Proto)."""


def same_origin(connection: HTTPConnection) -> bool:
    """A websocket's handshake came from a page of this site: a browser always sends
    Origin there, and cookies go with it (no CORS guards websockets). An origin is the
    scheme as well as the host and port: a page of http://host is not one of https://host."""
    origin = connection.headers.get("origin")
    if origin is None:
        return True  # not a browser: it holds the cookie itself
    scheme, separator, authority = origin.partition("://")
    own_scheme = PAGE_SCHEME_OF_SOCKET.get(connection.url.scheme)
    host = connection.headers.get("host", "")
    return bool(separator) and scheme == own_scheme and authority.rstrip("/") == host


def require_login(connection: HTTPConnection) -> Login:
    is_websocket = connection.scope["type"] == "websocket"
    login = cookie_login(connection) if not is_websocket or same_origin(connection) else None
    if login is None:
        if is_websocket:
            raise WebSocketException(status.WS_1008_POLICY_VIOLATION, WEBSOCKET_REFUSED)
        raise LoginRequiredError()
    connection.state.admin_login = login
    return login


LoginDep = Annotated[Login, Depends(require_login)]


async def require_csrf(connection: HTTPConnection, login: LoginDep) -> None:
    """Every request but GET, HEAD and OPTIONS carries the login's CSRF token (403)."""
    if not isinstance(connection, Request) or connection.method in SAFE_METHODS:
        return
    given = connection.headers.get(CSRF_HEADER)
    if given is None:
        field = (await connection.form()).get(CSRF_FIELD)
        given = field if isinstance(field, str) else None
    if given is None or not hmac.compare_digest(given.encode(), login.session.csrf_token.encode()):
        raise HTTPException(status.HTTP_403_FORBIDDEN, CSRF_REFUSED)


def current_experimenter(login: LoginDep) -> Experimenter:
    return login.experimenter


CurrentExperimenter = Annotated[Experimenter, Depends(current_experimenter)]
"""Who is acting (resolved once per request: the router's guard already did)."""

GUARDS = (Depends(require_login), Depends(require_csrf))


def admin_router(**kwargs: Any) -> APIRouter:
    """An APIRouter whose every route needs a login and, if it changes state, its CSRF
    token, and reads a JSON body as text (:class:`TextJsonRoute`)."""
    dependencies = [*GUARDS, *kwargs.pop("dependencies", ())]
    return APIRouter(dependencies=dependencies, route_class=TextJsonRoute, **kwargs)
