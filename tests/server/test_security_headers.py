"""The security headers (issue 17): every answer of every route the app serves has the
ones its kind needs, whether it is a page, JSON, a static file, a redirect or an error,
for a visitor and for a logged-in experimenter; and what each policy allows."""

from __future__ import annotations

import base64
import hashlib
import re

import pytest
from fastapi.testclient import TestClient
from sqlmodel import Session

from controllers import SYSTEM_NAMES
from server.settings import Settings
from server.webapp.app import create_app
from study.participants.enrolment import create_study
from tests.lab import LAB_CONTACT
from tests.server.test_admin_access import routes_of
from tests.server.test_spectate import watched

only_sqlite = pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
"""The headers do not depend on the database."""
SAMPLE_PARAMETERS = re.compile(r"\{[^}]+\}")
VIEW_PAGE = re.compile(r"/viewer/[^/]+/(inset/)?|/admin/(spectate|playbacks)/[^/]+/viewer/")


def _directives(policy: str) -> dict[str, set[str]]:
    parts = (part.split() for part in policy.split(";") if part.strip())
    return {name: set(sources) for name, *sources in parts}


def _addresses(app, participant_token: str) -> list[tuple[str, str]]:
    """(method, address) of every HTTP route, with sample path parameters (mostly ones that
    do not exist: the error answers need their headers too), and a static file."""
    found = []
    for path, kind, route in routes_of(app):
        if kind == "mount":
            found.append(("GET", f"{path}/app.css"))
        elif kind == "http":
            address = SAMPLE_PARAMETERS.sub("1", path.replace("{token}", participant_token))
            found += [(method, address) for method in sorted(route.original_route.methods - {"HEAD"})]
    return found


def _check(method: str, address: str, answer) -> list[str]:
    """What is wrong with the answer's security headers (nothing: [])."""
    headers, wrong = answer.headers, []
    where = f"{method} {address} ({answer.status_code})"
    html = headers.get("content-type", "").startswith("text/html")
    if headers.get("x-content-type-options") != "nosniff":
        wrong.append(f"{where}: no nosniff")
    if headers.get("x-frame-options") != "SAMEORIGIN":
        wrong.append(f"{where}: X-Frame-Options is {headers.get('x-frame-options')}")
    policy = _directives(headers.get("content-security-policy", ""))
    if policy.get("frame-ancestors") != {"'self'"}:
        wrong.append(f"{where}: frame-ancestors {policy.get('frame-ancestors')}")
    admin_page = html and address.startswith("/admin") and not VIEW_PAGE.fullmatch(address)
    referrer = "same-origin" if admin_page else "no-referrer"
    if headers.get("referrer-policy") != referrer:
        wrong.append(f"{where}: Referrer-Policy {headers.get('referrer-policy')}, not {referrer}")
    if address.startswith(("/p/", "/api/p/")) and headers.get("cache-control") != "no-store":
        wrong.append(f"{where}: a participant's answer may be stored ({headers.get('cache-control')})")
    if html and address not in ("/docs", "/redoc", "/docs/oauth2-redirect"):
        scripts = policy.get("script-src", set())
        if policy.get("default-src") != {"'none'"} or policy.get("connect-src", set()) - {
            "'self'",
            "data:",
            "blob:",
        }:
            wrong.append(f"{where}: a page may load or connect elsewhere: {policy}")
        made = set() if VIEW_PAGE.fullmatch(address) else {"'unsafe-eval'"}  # viser's needs it (policies.py)
        if ({"'unsafe-inline'"} | made) & scripts or any("://" in source for source in scripts):
            wrong.append(f"{where}: a page may run inline, made or another site's scripts: {scripts}")
    elif not html and policy.get("default-src") != {"'none'"}:
        wrong.append(f"{where}: a non-page answer allows content: {policy}")
    return wrong


@pytest.fixture
def participant_token(engine) -> str:
    with Session(engine) as db:
        _, (participant,) = create_study(
            db, "paper-user-study", 1, contact=LAB_CONTACT, known_systems=SYSTEM_NAMES, seed=3
        )
        return participant.token


@only_sqlite
def test_every_route_answers_with_the_headers_of_its_kind(admin_client, participant_token):
    """Logged in, then as a visitor (the cookie dropped)."""
    wrong = []
    for _ in ("experimenter", "visitor"):
        for method, address in _addresses(admin_client.app, participant_token):
            answer = admin_client.request(method, address, follow_redirects=False)
            wrong += _check(method, address, answer)
        admin_client.cookies.clear()
    assert wrong == []


@only_sqlite
def test_the_pages_of_each_kind_get_their_policies(admin_client, participant_token):
    """A participant's page, an admin page, the sandbox: their own scripts only; JSON
    of the participant's not stored."""
    for address in (f"/p/{participant_token}", "/admin/", "/", "/joystick"):
        answer = admin_client.get(address)
        assert answer.status_code == 200, address
        policy = _directives(answer.headers["content-security-policy"])
        assert policy["script-src"] == {"'self'"}, address
        assert policy["connect-src"] == {"'self'"}, address
    assert admin_client.get(f"/api/p/{participant_token}").headers["cache-control"] == "no-store"


@pytest.fixture
def viewer_client():
    """One sandbox place: the sandbox takes half of max_sessions (its share), rounded down."""
    with TestClient(create_app(Settings(max_sessions=2))) as client:
        yield client


def test_the_view_page_runs_only_its_own_inline_script_and_connects_to_this_site(viewer_client):
    token = viewer_client.post("/api/sessions", json={"scene": "practice", "system": "png"}).json()["token"]
    try:
        page = viewer_client.get(f"/viewer/{token}/")
        assert page.status_code == 200
        policy = _directives(page.headers["content-security-policy"])
        (loader,) = re.findall(r"<script[^>]*>(.*?)</script>", page.text, re.S)
        digest = base64.b64encode(hashlib.sha256(loader.encode()).digest()).decode()
        assert f"'sha256-{digest}'" in policy["script-src"], "the page's own loader may run"
        assert {source for source in policy["script-src"] if not source.startswith("'sha256-")} == {
            "'wasm-unsafe-eval'",
            "'unsafe-eval'",
        }
        assert policy["connect-src"] <= {"'self'", "data:", "blob:"}
        assert page.headers["referrer-policy"] == "no-referrer"
    finally:
        viewer_client.delete(f"/api/sessions/{token}")


def test_a_view_page_that_names_another_server_is_refused_in_words(viewer_client):
    token = viewer_client.post("/api/sessions", json={"scene": "practice", "system": "png"}).json()["token"]
    try:
        page = f"/viewer/{token}/"
        own = f"ws://testserver/viewer/{token}"
        for query in (
            "websocket=ws://127.0.0.1:9/",
            f"websocket={own}&websocket=wss://elsewhere/",
            f"websocket={own}/x",
            "playbackPath=/x.viser",
        ):
            refused = viewer_client.get(f"{page}?{query}")
            assert refused.status_code == 400, query
            assert "without a" in refused.text, query
        assert viewer_client.get(f"{page}?websocket={own}").status_code == 200, (
            "its own socket, as viser writes it"
        )
        assert viewer_client.get(f"{page}?fixedDpr=0.5").status_code == 200
    finally:
        viewer_client.delete(f"/api/sessions/{token}")


def test_the_api_description_is_off_in_production():
    production = Settings(viewer=False, environment="production", secret_key="k" * 40)
    with TestClient(create_app(production)) as client:
        for address in ("/docs", "/redoc", "/openapi.json"):
            assert client.get(address).status_code == 404, address
    with TestClient(create_app(Settings(viewer=False))) as client:
        assert client.get("/openapi.json").status_code == 200, "kept in development"
        assert client.get("/docs").status_code == 200


@only_sqlite
def test_the_spectate_view_is_not_found_while_no_trial_runs(admin_client, engine):
    with Session(engine) as db:
        _, (participant,) = create_study(
            db, "paper-user-study", 1, contact=LAB_CONTACT, known_systems=SYSTEM_NAMES, seed=3
        )
        participant_id = participant.id
    answer = admin_client.get(f"/admin/spectate/{watched(admin_client, participant_id)}/viewer/")
    assert answer.status_code == 404
    assert "No trial of this participant is running now." in answer.text
