"""Logging in and out: ``GET/POST /admin/login`` (public) and ``POST /admin/logout``.

The login form carries a pre-session CSRF token (security/login_form.py). Logins are
counted per account name, per address and over the server (security/rate_limits.py);
past a limit the answer is 429 with when to try again, before any password is checked.
Passwords are checked in turn (security/password_checks.py): a login that finds the
line full, or waits too long, is answered 503 with when to try again, unchecked.
"""

from __future__ import annotations

import math
from datetime import timedelta
from typing import Annotated

from fastapi import APIRouter, Form, Request, status
from fastapi.responses import RedirectResponse, Response
from sqlmodel import Session

from server.webapp.security import admin_router, admin_templates
from server.webapp.security.app_state import security_of
from server.webapp.security.cookies import (
    LOGIN_FORM_COOKIE,
    LOGIN_PATH,
    clear_admin_cookie,
    set_admin_cookie,
    set_login_form_cookie,
)
from server.webapp.security.guard import LoginDep, cookie_login
from server.webapp.security.login_form import LOGIN_FORM_MAX_AGE_S, form_token, new_nonce, token_valid
from server.webapp.security.next_page import local_admin_page
from server.webapp.security.password_checks import BusyError
from server.webapp.security.rate_limits import Refusal
from study.accounts.experimenters import authenticate
from study.accounts.login_sessions import log_out, open_login, record_failed_login
from study.storage.tables import utc_now

router = APIRouter()
guarded = admin_router()

NOTICES = {
    "ended": "Your login has ended (it expired, or was logged out): please log in again.",
    "not-done": "Your login had ended, so that was not done: log in again, then do it again.",
    "logged-out": "You are logged out.",
}
"""What the login page says above its form, by the key in its ``notice`` query."""
WRONG = "Wrong name or password."
EXPIRED = "The login form had expired (or came from another site): please log in again."
MAX_NAME_CHARACTERS = 200
MAX_PASSWORD_CHARACTERS = 2048


def _form(
    request: Request,
    next_page: str,
    *,
    error: str | None = None,
    status_code: int = 200,
    name: str = "",
    notice: str | None = None,
) -> Response:
    """The login page, with a form token bound to the login form cookie; ``name`` is the
    name typed before (the password never comes back)."""
    key = security_of(request.app).signing_key
    nonce = request.cookies.get(LOGIN_FORM_COOKIE) or new_nonce()
    request.state.login_form_token = form_token(key, nonce)
    context = {"next": next_page, "error": error, "name": name, "notice": NOTICES.get(notice or "")}
    response = admin_templates.TemplateResponse(request, "admin/login.html", context, status_code=status_code)
    set_login_form_cookie(response, request, nonce, LOGIN_FORM_MAX_AGE_S)
    response.headers["Cache-Control"] = "no-store"
    return response


@router.get(LOGIN_PATH, include_in_schema=False)
def login_page(request: Request, next: str | None = None, notice: str | None = None) -> Response:
    next_page = local_admin_page(next)
    if cookie_login(request) is not None:
        return RedirectResponse(next_page, status.HTTP_303_SEE_OTHER)
    return _form(request, next_page, notice=notice)


@router.post(LOGIN_PATH, include_in_schema=False)
def log_in(
    request: Request,
    name: Annotated[str, Form(max_length=MAX_NAME_CHARACTERS)],
    password: Annotated[str, Form(max_length=MAX_PASSWORD_CHARACTERS)],
    csrf_token: Annotated[str, Form(max_length=200)] = "",
    next: Annotated[str, Form(max_length=2000)] = "",
) -> Response:
    next_page = local_admin_page(next)
    security = security_of(request.app)
    if not token_valid(security.signing_key, request.cookies.get(LOGIN_FORM_COOKIE), csrf_token):
        return _form(request, next_page, error=EXPIRED, status_code=status.HTTP_403_FORBIDDEN, name=name)
    address = request.client.host if request.client is not None else "unknown"
    settings = request.app.state.settings
    refusal = security.limiter.attempt(name, address)
    if refusal is not None:
        return _too_many(request, next_page, refusal, name)
    with Session(request.app.state.engine) as session:
        try:
            with security.checks.place() as turn:
                turn.wait()
                experimenter = authenticate(session, name, password)
        except BusyError:
            return _busy(request, next_page, security.checks.wait_s, name)
        if experimenter is None:
            security.limiter.failed(address)
            record_failed_login(session, name, address=address)
            return _form(request, next_page, error=WRONG, status_code=status.HTTP_401_UNAUTHORIZED, name=name)
        security.limiter.succeeded(name)
        lifetime_s = settings.admin_session_hours * 3600
        secret, _ = open_login(session, experimenter, lifetime_s=lifetime_s, address=address)
    response = RedirectResponse(next_page, status.HTTP_303_SEE_OTHER)
    set_admin_cookie(response, request, secret, int(lifetime_s))
    response.delete_cookie(LOGIN_FORM_COOKIE, path=LOGIN_PATH)
    return response


def _in_words(seconds: int) -> str:
    at = (utc_now() + timedelta(seconds=seconds)).strftime("%H:%M:%S UTC")
    after = f"{seconds} seconds" if seconds < 120 else f"{math.ceil(seconds / 60)} minutes"
    return f"{after} (at {at})"


def _too_many(request: Request, next_page: str, refusal: Refusal, name: str) -> Response:
    seconds = max(1, math.ceil(refusal.wait_s))
    message = f"Login refused {refusal.because}: try again in {_in_words(seconds)}."
    response = _form(
        request, next_page, error=message, status_code=status.HTTP_429_TOO_MANY_REQUESTS, name=name
    )
    response.headers["Retry-After"] = str(seconds)
    return response


def _busy(request: Request, next_page: str, wait_s: float, name: str) -> Response:
    seconds = max(1, math.ceil(wait_s))
    message = (
        "The server is busy checking other logins, so this one was not checked:"
        f" try again in {_in_words(seconds)}."
    )
    response = _form(
        request, next_page, error=message, status_code=status.HTTP_503_SERVICE_UNAVAILABLE, name=name
    )
    response.headers["Retry-After"] = str(seconds)
    return response


@guarded.post("/admin/logout", include_in_schema=False)
def logout(request: Request, login: LoginDep) -> Response:
    with Session(request.app.state.engine) as session:
        log_out(session, login)
    response = RedirectResponse(f"{LOGIN_PATH}?notice=logged-out", status.HTTP_303_SEE_OTHER)
    clear_admin_cookie(response, request)
    return response


router.include_router(guarded)
