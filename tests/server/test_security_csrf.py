"""CSRF: every state-changing admin request carries its login's token, in the
X-CSRF-Token header or the csrf_token form field. Without it (missing, wrong, another
login's) the answer is 403 in one sentence, and nothing is changed."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient
from sqlmodel import Session, func, select

from server.settings import Settings
from server.webapp.app import create_app
from server.webapp.security.cookies import ADMIN_COOKIE
from server.webapp.security.guard import CSRF_REFUSED
from study.accounts.experimenters import experimenter_by_name
from study.accounts.login_sessions import open_login
from study.storage.tables import AuditEntry
from tests.server.admin import PROBE_API, PROBE_PAGE, admin_post, csrf_of, log_in, make_account, probe_router


@pytest.fixture
def client(database_url, experimenter):
    app = create_app(Settings(viewer=False, database_url=database_url))
    app.include_router(probe_router())
    made = TestClient(app)
    assert log_in(made, experimenter.name, experimenter.password).status_code == 303
    return made


def _probes(engine) -> int:
    with Session(engine) as session:
        return session.exec(select(func.count()).where(AuditEntry.action == "probe")).one()


def _other_login_token(engine) -> str:
    """The CSRF token of another experimenter's valid login."""
    bob = make_account(engine, "bob")
    with Session(engine) as session:
        account = experimenter_by_name(session, bob.name)
        assert account is not None
        _, opened = open_login(session, account, lifetime_s=3600, address=None)
        return opened.csrf_token


def test_the_login_token_lets_a_form_and_a_json_post_through(client, engine):
    assert admin_post(client, PROBE_PAGE, data={"note": "x"}).status_code == 200
    assert admin_post(client, PROBE_API, json={}).status_code == 200
    assert admin_post(client, PROBE_API).status_code == 200  # an empty body: the header
    assert _probes(engine) == 3


@pytest.mark.parametrize("which", ["missing", "wrong", "another login's", "another login's in the form"])
def test_a_post_without_the_login_token_is_403_and_changes_nothing(client, engine, which):
    token = {"missing": None, "wrong": csrf_of(client)[:-2] + "xx"}.get(which) or _other_login_token(engine)
    in_form = which.endswith("form") or which == "missing"

    if in_form:
        form = {"note": "x"} if token is None else {"note": "x", "csrf_token": token}
        page = client.post(PROBE_PAGE, data=form)
        api = client.post(PROBE_API, json={"csrf_token": token})  # a JSON body's field is no token
    else:
        page = client.post(PROBE_PAGE, data={"note": "x"}, headers={"X-CSRF-Token": token})
        api = client.post(PROBE_API, json={}, headers={"X-CSRF-Token": token})

    assert page.status_code == 403
    assert "CSRF token" in page.text
    assert "<h1>Refused</h1>" in page.text
    assert api.status_code == 403
    assert api.json() == {"detail": CSRF_REFUSED}
    assert _probes(engine) == 0


def test_a_get_needs_no_token(client):
    assert client.get(PROBE_API).json() == {"experimenter": "alice"}


def test_a_token_is_no_login(database_url, engine, client):
    """A CSRF token without the cookie opens nothing: the login comes first."""
    token = csrf_of(client)
    client.cookies.delete(ADMIN_COOKIE)

    response = client.post(PROBE_API, json={}, headers={"X-CSRF-Token": token})

    assert response.status_code == 401
    assert _probes(engine) == 0


def test_the_admin_client_fixture_is_logged_in_and_posts_with_its_token(admin_client):
    assert csrf_of(admin_client)
    assert admin_client.post("/admin/logout", follow_redirects=False).status_code == 403
    response = admin_post(admin_client, "/admin/logout")
    assert response.status_code == 303
    assert response.headers["location"] == "/admin/login?notice=logged-out"
