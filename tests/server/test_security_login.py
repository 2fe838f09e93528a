"""Logging in and out of the admin pages: the cookie, the login form's own CSRF token,
where a login leads (never off the site), logout and expiry, and the audit of logins."""

from __future__ import annotations

from datetime import timedelta

import pytest
from fastapi.testclient import TestClient
from sqlmodel import Session, col, select

from server.settings import Settings
from server.webapp.app import create_app
from server.webapp.security.cookies import ADMIN_COOKIE, LOGIN_FORM_COOKIE
from server.webapp.security.login_form import LOGIN_FORM_MAX_AGE_S, form_token
from study.accounts.login_sessions import UNKNOWN_NAME, token_hash
from study.storage.tables import AdminSession, AuditEntry, utc_now
from tests.server.admin import (
    PROBE_API,
    PROBE_PAGE,
    admin_post,
    csrf_of,
    log_in,
    login_form_token,
    probe_router,
)


@pytest.fixture
def app(database_url):
    made = create_app(Settings(viewer=False, database_url=database_url))
    made.include_router(probe_router())
    return made


@pytest.fixture
def client(app):
    """No lifespan: the login pages need no trial runner (and two clients may share the app)."""
    return TestClient(app)


def _cookie_header(response, name):
    headers = [h for h in response.headers.get_list("set-cookie") if h.startswith(f"{name}=")]
    assert len(headers) == 1, response.headers.get_list("set-cookie")
    return headers[0].lower()


def _sessions(engine):
    with Session(engine) as session:
        return list(session.exec(select(AdminSession)))


def _actions(engine):
    with Session(engine) as session:
        return [(e.action, e.actor) for e in session.exec(select(AuditEntry).order_by(col(AuditEntry.id)))]


def test_a_login_sets_an_httponly_lax_cookie_whose_secret_is_stored_only_hashed(client, experimenter, engine):
    response = log_in(client, experimenter.name, experimenter.password)

    assert response.status_code == 303
    assert response.headers["location"] == "/admin/"
    cookie = _cookie_header(response, ADMIN_COOKIE)
    assert "httponly" in cookie
    assert "samesite=lax" in cookie
    assert "path=/" in cookie
    assert "secure" not in cookie  # plain HTTP: a Secure cookie would never come back
    secret = client.cookies[ADMIN_COOKIE]
    (stored,) = _sessions(engine)
    assert stored.token_hash == token_hash(secret) != secret
    assert secret not in {stored.token_hash, stored.csrf_token}
    assert ("login", experimenter.name) in _actions(engine)


def test_over_https_the_cookie_is_secure(app, experimenter):
    client = TestClient(app, base_url="https://testserver")
    response = log_in(client, experimenter.name, experimenter.password)

    assert response.status_code == 303
    assert "secure" in _cookie_header(response, ADMIN_COOKIE)


def test_a_wrong_password_is_401_sets_no_cookie_and_is_audited(client, experimenter, engine):
    response = log_in(client, experimenter.name, "not the password at all")

    assert response.status_code == 401
    assert "Wrong name or password" in response.text
    assert ADMIN_COOKIE not in client.cookies
    assert _sessions(engine) == []
    assert _actions(engine)[-1] == ("login.failed", experimenter.name)


def test_a_failed_login_keeps_the_name_typed_and_never_the_password(client, experimenter):
    response = log_in(client, experimenter.name, "not the password at all")

    assert f'value="{experimenter.name}"' in response.text
    assert "not the password at all" not in response.text


def test_an_unknown_name_gets_the_same_answer_and_what_was_typed_is_not_kept(client, experimenter, engine):
    typed = "my-password-in-the-wrong-field"
    response = log_in(client, typed, experimenter.password)

    assert response.status_code == 401
    assert "Wrong name or password" in response.text
    assert _actions(engine)[-1] == ("login.failed", UNKNOWN_NAME)
    assert typed not in str(_actions(engine))


def test_a_disabled_account_cannot_log_in(client, experimenter, engine):
    from study.accounts.experimenters import disable_experimenter

    with Session(engine) as session:
        disable_experimenter(session, experimenter.name, actor="cli:test")

    assert log_in(client, experimenter.name, experimenter.password).status_code == 401


@pytest.mark.parametrize(
    "next_page",
    [
        "https://evil.example/admin/",
        "//evil.example/admin/",
        "/\\evil.example",
        "\\\\evil.example",
        "/admin\t//evil.example",
        "/admin@evil.example",
        "/sandbox",
        "javascript:alert(1)",
        "/admin/login?next=//evil.example",
    ],
)
def test_a_login_never_leads_off_the_admin_side(client, experimenter, next_page):
    response = log_in(client, experimenter.name, experimenter.password, next_page=next_page)

    assert response.status_code == 303
    assert response.headers["location"] == "/admin/"


def test_a_login_leads_back_to_the_admin_page_asked_for(client, experimenter):
    response = log_in(client, experimenter.name, experimenter.password, next_page="/admin/audit?page=2")

    assert response.headers["location"] == "/admin/audit?page=2"


def test_an_anonymous_page_request_is_sent_to_the_login_page_and_back(client, experimenter):
    response = client.get(f"{PROBE_PAGE}?speed=2", follow_redirects=False)
    assert response.status_code == 303
    assert response.headers["location"] == f"/admin/login?next={PROBE_PAGE}%3Fspeed%3D2"

    response = client.get(response.headers["location"])
    assert response.status_code == 200
    login = log_in(client, experimenter.name, experimenter.password, next_page=f"{PROBE_PAGE}?speed=2")
    assert login.headers["location"] == f"{PROBE_PAGE}?speed=2"
    assert client.get(login.headers["location"]).text == f"<p>hello {experimenter.name}</p>"


def test_the_login_form_refuses_a_post_without_its_own_cookie(app, experimenter, engine):
    """Login CSRF: another site can post the form, but cannot set the form's cookie."""
    token = login_form_token(TestClient(app))  # a token, but another browser's
    stranger = TestClient(app)
    form = {"name": experimenter.name, "password": experimenter.password, "csrf_token": token}

    response = stranger.post("/admin/login", data=form, follow_redirects=False)

    assert response.status_code == 403
    assert "expired" in response.text
    assert ADMIN_COOKIE not in stranger.cookies
    assert _sessions(engine) == []


def test_the_login_form_refuses_a_missing_or_stale_token(app, client, experimenter, engine):
    login_form_token(client)
    nonce = client.cookies[LOGIN_FORM_COOKIE]
    key = app.state.admin_security.signing_key
    stale = form_token(key, nonce, issued_s=int(utc_now().timestamp()) - LOGIN_FORM_MAX_AGE_S - 5)
    for token in ("", stale, form_token(b"another key", nonce)):
        form = {"name": experimenter.name, "password": experimenter.password, "csrf_token": token}
        assert client.post("/admin/login", data=form, follow_redirects=False).status_code == 403
    assert _sessions(engine) == []


def test_logout_ends_the_session_and_its_cookie_opens_nothing_after(client, experimenter, engine):
    log_in(client, experimenter.name, experimenter.password)
    secret = client.cookies[ADMIN_COOKIE]

    response = admin_post(client, "/admin/logout")

    assert response.status_code == 303
    assert response.headers["location"] == "/admin/login?notice=logged-out"
    assert "You are logged out." in client.get(response.headers["location"]).text
    (stored,) = _sessions(engine)
    assert stored.revoked_at is not None
    assert _actions(engine)[-1] == ("logout", experimenter.name)
    client.cookies.set(ADMIN_COOKIE, secret)  # a copy of the cookie kept from before
    assert client.get(PROBE_API).status_code == 401
    assert client.get(PROBE_PAGE, follow_redirects=False).status_code == 303


def test_an_expired_session_opens_nothing(client, experimenter, engine):
    log_in(client, experimenter.name, experimenter.password)
    assert csrf_of(client)
    with Session(engine) as session:
        (stored,) = session.exec(select(AdminSession)).all()
        stored.expires_at = utc_now() - timedelta(seconds=1)
        session.add(stored)
        session.commit()

    assert client.get(PROBE_API).status_code == 401
    assert client.get(PROBE_PAGE, follow_redirects=False).status_code == 303


def test_the_session_lasts_the_hours_of_the_settings(database_url, experimenter, engine):
    client = TestClient(create_app(Settings(viewer=False, database_url=database_url, admin_session_hours=2)))
    response = log_in(client, experimenter.name, experimenter.password)

    (stored,) = _sessions(engine)
    assert stored.expires_at - stored.created_at == timedelta(hours=2)
    assert f"max-age={2 * 3600}" in _cookie_header(response, ADMIN_COOKIE)


def test_a_logged_in_visit_to_the_login_page_goes_on(client, experimenter):
    log_in(client, experimenter.name, experimenter.password)

    response = client.get("/admin/login", params={"next": "/admin/audit"}, follow_redirects=False)

    assert response.status_code == 303
    assert response.headers["location"] == "/admin/audit"


def test_an_error_under_admin_is_an_admin_page_with_the_nav_only_when_logged_in(client, experimenter):
    anonymous = client.get("/admin/no/such/page")
    assert anonymous.status_code == 404
    assert '<body class="admin">' in anonymous.text
    assert "Log out" not in anonymous.text
    assert 'href="/"' not in anonymous.text  # the sandbox's error page links its start page

    log_in(client, experimenter.name, experimenter.password)
    responses = {
        403: client.post(PROBE_PAGE, data={"note": "x"}),  # no CSRF token: refused inside the guard
        404: client.get("/admin/no/such/page"),
        413: admin_post(client, PROBE_PAGE, data={"note": "x" * 20_000}),  # refused before any route
    }

    for code, response in responses.items():
        assert response.status_code == code
        assert '<body class="admin">' in response.text
        assert "Log out" in response.text


def test_admin_pages_may_be_framed_only_by_this_site(client):
    for response in (client.get("/admin/login"), client.get("/admin/no/such/page")):
        assert response.headers["X-Frame-Options"] == "SAMEORIGIN"
        policy = [part.strip() for part in response.headers["Content-Security-Policy"].split(";")]
        assert "frame-ancestors 'self'" in policy
        assert response.headers["X-Content-Type-Options"] == "nosniff"


def test_a_form_sent_after_the_login_ended_says_it_was_not_done_and_leads_back_to_its_page(
    client, experimenter, engine
):
    log_in(client, experimenter.name, experimenter.password)
    admin_post(client, "/admin/logout")
    client.cookies.set(ADMIN_COOKIE, "a login that has ended")  # the other tab's cookie
    form_page = f"http://testserver{PROBE_PAGE}?tab=2"

    response = client.post(
        PROBE_PAGE, data={"note": "x"}, headers={"Referer": form_page}, follow_redirects=False
    )

    assert response.status_code == 303
    assert response.headers["location"] == f"/admin/login?next={PROBE_PAGE}%3Ftab%3D2&notice=not-done"
    page = client.get(response.headers["location"]).text
    assert "so that was not done" in page
    assert ("probe", experimenter.name) not in _actions(engine)
    elsewhere = {"Referer": "https://evil.example/admin/x"}  # another site's page is no way back
    response = client.post(PROBE_PAGE, data={}, headers=elsewhere, follow_redirects=False)
    assert response.headers["location"] == "/admin/login?next=/admin/&notice=not-done"


def test_a_page_asked_for_after_the_login_ended_says_so(client):
    client.cookies.set(ADMIN_COOKIE, "a login that has ended")
    response = client.get(PROBE_PAGE, follow_redirects=False)
    assert response.headers["location"] == f"/admin/login?next={PROBE_PAGE}&notice=ended"

    client.cookies.delete(ADMIN_COOKIE)  # a first visit: nothing has ended
    assert (
        client.get(PROBE_PAGE, follow_redirects=False).headers["location"]
        == f"/admin/login?next={PROBE_PAGE}"
    )
