"""The cookies of the admin side: the login (a session's secret) and the login form's
own (its pre-session CSRF secret). HttpOnly, SameSite, and Secure when the request came
over HTTPS (behind a reverse proxy, uvicorn's proxy headers say so: docs/security.md)."""

from __future__ import annotations

from starlette.requests import HTTPConnection
from starlette.responses import Response

ADMIN_COOKIE = "pointandgo_admin"
"""The login: a session's random secret (study.accounts.login_sessions)."""
LOGIN_FORM_COOKIE = "pointandgo_login_form"
"""The login form's pre-session secret, which its CSRF token is bound to."""
LOGIN_PATH = "/admin/login"


def is_https(connection: HTTPConnection) -> bool:
    return connection.url.scheme in ("https", "wss")


def set_admin_cookie(response: Response, request: HTTPConnection, secret: str, max_age_s: int) -> None:
    response.set_cookie(
        ADMIN_COOKIE,
        secret,
        max_age=max_age_s,
        path="/",
        httponly=True,
        samesite="lax",
        secure=is_https(request),
    )


def clear_admin_cookie(response: Response, request: HTTPConnection) -> None:
    response.delete_cookie(ADMIN_COOKIE, path="/", httponly=True, samesite="lax", secure=is_https(request))


def set_login_form_cookie(response: Response, request: HTTPConnection, nonce: str, max_age_s: int) -> None:
    response.set_cookie(
        LOGIN_FORM_COOKIE,
        nonce,
        max_age=max_age_s,
        path=LOGIN_PATH,
        httponly=True,
        samesite="strict",
        secure=is_https(request),
    )
