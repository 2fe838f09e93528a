"""Helpers for tests of the admin side: accounts, logging a TestClient in, and requests
that carry the login's CSRF token."""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Annotated, Any

import httpx2
import pytest
from fastapi import APIRouter, Form, Request
from fastapi.responses import HTMLResponse
from fastapi.testclient import TestClient
from pwdlib import PasswordHash
from pwdlib.hashers.argon2 import Argon2Hasher
from sqlmodel import Session

from server.webapp.security import CurrentExperimenter, admin_router
from server.webapp.security.cookies import ADMIN_COOKIE
from study.accounts import audit, passwords
from study.accounts.experimenters import create_experimenter
from study.accounts.login_sessions import login_of
from study.storage.tables import Experimenter

PASSWORD = "a long enough test password"

CHEAP_ARGON2 = Argon2Hasher(time_cost=1, memory_cost=1024, parallelism=1)
"""argon2id at 1 MiB and one pass. A hash and its check took 0.02 s against 1.6 s with
the real parameters, on the 2-core test machine at a load average of 14. The real
parameters are tested in tests/study/test_accounts_passwords.py and test_accounts.py."""


def cheap_password_hashing(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """Accounts made and checked with :data:`CHEAP_ARGON2` while it runs (a fixture's body)."""
    monkeypatch.setattr(passwords, "_hasher", PasswordHash((CHEAP_ARGON2,)))
    passwords.dummy_hash.cache_clear()
    yield
    passwords.dummy_hash.cache_clear()


@dataclass(frozen=True)
class Account:
    """An experimenter account made for a test, with its password in clear."""

    id: int
    name: str
    password: str


def make_account(engine: Any, name: str = "alice", password: str = PASSWORD) -> Account:
    with Session(engine) as session:
        made = create_experimenter(session, name, password, actor="cli:test")
        assert made.id is not None
        return Account(made.id, made.name, password)


def login_form_token(client: TestClient, next_page: str | None = None) -> str:
    """GET the login page (which sets its form cookie) and read the form's token."""
    response = client.get("/admin/login", params={"next": next_page} if next_page else None)
    assert response.status_code == 200, response.text
    found = re.search(r'name="csrf_token" value="([^"]+)"', response.text)
    assert found is not None, "the login form has no csrf_token field"
    return found.group(1)


def log_in(client: TestClient, name: str, password: str, next_page: str = "") -> httpx2.Response:
    """Fill in and send the login form as a browser would; the response is not followed."""
    token = login_form_token(client)
    form = {"name": name, "password": password, "csrf_token": token, "next": next_page}
    return client.post("/admin/login", data=form, follow_redirects=False)


def csrf_of(client: TestClient) -> str:
    """The CSRF token of the login the client's cookie holds."""
    secret = client.cookies.get(ADMIN_COOKIE)
    assert secret, "the client is not logged in"
    with Session(client.app.state.engine) as session:  # type: ignore[attr-defined]
        login = login_of(session, secret)
    assert login is not None, "the client's login is not valid"
    return login.session.csrf_token


def admin_post(
    client: TestClient,
    url: str,
    data: dict[str, Any] | None = None,
    json: Any = None,
    **kwargs: Any,
) -> httpx2.Response:
    """POST with the login's CSRF token: in the form (``data``) or, for JSON and empty
    bodies, in the X-CSRF-Token header. Redirects are not followed unless asked."""
    kwargs.setdefault("follow_redirects", False)
    token = csrf_of(client)
    if json is not None or data is None:
        headers = {**kwargs.pop("headers", {}), "X-CSRF-Token": token}
        return client.post(url, json=json, headers=headers, **kwargs)
    return client.post(url, data={**data, "csrf_token": token}, **kwargs)


PROBE_PAGE = "/admin/probe"
PROBE_API = "/api/admin/probe"


def probe_router() -> APIRouter:
    """Admin routes for the guard's tests, independent of the real pages: a page and a
    JSON GET, and a form and a JSON POST that each write one audit entry (``probe``)."""
    router = admin_router()

    def _write(request: Request, experimenter: Experimenter) -> None:
        with Session(request.app.state.engine) as session:
            audit.record(session, actor=experimenter, action="probe")
            session.commit()

    @router.get(PROBE_PAGE, response_class=HTMLResponse)
    def page(experimenter: CurrentExperimenter) -> str:
        return f"<p>hello {experimenter.name}</p>"

    @router.get(PROBE_API)
    def read(experimenter: CurrentExperimenter) -> dict[str, str]:
        return {"experimenter": experimenter.name}

    @router.post(PROBE_PAGE, response_class=HTMLResponse)
    def form(request: Request, experimenter: CurrentExperimenter, note: Annotated[str, Form()] = "") -> str:
        _write(request, experimenter)
        return "<p>done</p>"

    @router.post(PROBE_API)
    def write(request: Request, experimenter: CurrentExperimenter) -> dict[str, bool]:
        _write(request, experimenter)
        return {"done": True}

    return router
