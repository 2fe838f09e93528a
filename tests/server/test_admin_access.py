"""Access to the admin side. Every route of the app is either on the public list or guarded
by admin_router's login check; a route added without either fails here. Every guarded
route, HTTP or websocket, refuses an anonymous request and one that carries a
participant's token (as the admin cookie, a bearer header, a query or a path parameter):
pages answer 303 to the login page, /api/admin 401, websockets are closed with 1008. On
SQLite only (tests/databases.py ``ON_SQLITE``)."""

from __future__ import annotations

import re
from collections.abc import Iterator

import pytest
from fastapi import APIRouter, WebSocket
from fastapi.dependencies.models import Dependant
from fastapi.routing import iter_route_contexts
from fastapi.testclient import TestClient
from sqlmodel import Session, select
from starlette.routing import Mount, WebSocketRoute
from starlette.websockets import WebSocketDisconnect

from controllers import SYSTEM_NAMES
from server.settings import Settings
from server.webapp.app import create_app
from server.webapp.security import CurrentExperimenter, admin_router, experimenter_of_websocket
from server.webapp.security.cookies import ADMIN_COOKIE
from server.webapp.security.guard import require_login
from study.participants.enrolment import create_study
from study.storage.tables import Participant
from tests.databases import ON_SQLITE
from tests.lab import LAB_CONTACT
from tests.server.admin import log_in

pytestmark = ON_SQLITE

PUBLIC = (
    # FastAPI's own: the OpenAPI document and its viewers
    r"/openapi\.json",
    r"/docs",
    r"/docs/oauth2-redirect",
    r"/redoc",
    # the sandbox
    r"/",
    r"/sandbox",
    r"/joystick",
    r"/live/\{token\}",
    r"/api/sessions(/.*)?",
    r"/ws/.*",
    r"/viewer/.*",
    # a participant's own flow, opened by their token
    r"/p/\{token\}(/.*)?",
    r"/api/p/\{token\}(/.*)?",
    # whether the instance serves (the container's health check, the proxy)
    r"/healthz",
    # static files and the login page
    r"/static",
    r"/admin/login",
)
ADMIN_SIDE = re.compile(r"/(api/)?admin(/.*)?")


def _guarded(dependant: Dependant) -> bool:
    return any(d.call is require_login or _guarded(d) for d in dependant.dependencies)


def routes_of(app) -> Iterator[tuple[str, str, object]]:
    """(path, kind, route) of every route, as FastAPI serves them (included routers'
    routes with their routers' dependencies). kind: "http", "websocket" or "mount"."""
    for context in iter_route_contexts(app.routes):
        original = context.original_route
        kind = (
            "websocket"
            if isinstance(original, WebSocketRoute)
            else "mount"
            if isinstance(original, Mount)
            else "http"
        )
        yield context.path, kind, context


def is_guarded(route) -> bool:
    dependant = getattr(route, "dependant", None)  # a plain Starlette route has none
    return dependant is not None and _guarded(dependant)


def unguarded(app) -> list[str]:
    """Routes neither public nor guarded, and routes of the admin side that are not guarded."""
    found = []
    for path, kind, route in routes_of(app):
        public = any(re.fullmatch(pattern, path) for pattern in PUBLIC)
        if kind != "mount" and is_guarded(route):
            continue
        if not public or (ADMIN_SIDE.fullmatch(path) and path != "/admin/login"):
            found.append(f"{kind} {path}")
    return found


@pytest.fixture
def app(database_url):
    return create_app(Settings(viewer=False, database_url=database_url))


def test_every_route_is_public_or_guarded(app):
    assert unguarded(app) == []


def test_a_new_route_without_the_guard_is_found():
    app = create_app(Settings(viewer=False))
    careless = APIRouter()
    careless.add_api_route("/admin/forgotten", lambda: "open", methods=["POST"])
    careless.add_api_websocket_route("/admin/forgotten/ws", lambda websocket: None)
    careless.add_api_route("/reports", lambda: "open")
    app.include_router(careless)

    assert unguarded(app) == ["http /admin/forgotten", "websocket /admin/forgotten/ws", "http /reports"]


def test_the_admin_side_has_routes_to_guard(app):
    """The checks below are only as good as what they enumerate: the login and logout
    routes at least, and a websocket once spectating exists."""
    guarded = [path for path, kind, route in _guarded_routes(app)]
    assert "/admin/logout" in guarded
    assert all(ADMIN_SIDE.fullmatch(path) for path in guarded)


def _participants(engine, count):
    with Session(engine) as session:
        _, made = create_study(
            session, "paper-user-study", count, contact=LAB_CONTACT, known_systems=SYSTEM_NAMES, seed=3
        )
        return [(participant.id, participant.token) for participant in made]


@pytest.fixture
def participant_token(engine) -> str:
    return _participants(engine, 1)[0][1]


def test_a_participants_token_opens_only_their_own_flow(app, engine):
    (first_id, first), (second_id, second) = _participants(engine, 2)
    with TestClient(app) as client:
        for key, body in (("welcome", {}), ("consent", {"consent": True})):
            assert client.post(f"/api/p/{first}/steps/{key}", json=body).status_code == 200

        assert client.get(f"/api/p/{second}").json()["step"]["key"] == "welcome"
        assert client.get(f"/api/p/{first}").json()["step"]["key"] == "about-you"
        altered = first[:-1] + ("A" if first[-1] != "A" else "B")
        assert client.get(f"/api/p/{altered}").status_code == 404
        assert client.get(f"/p/{altered}").status_code == 404
    with Session(engine) as session:
        steps = {p.id: (p.step, p.consented_at is not None) for p in session.exec(select(Participant))}
    assert steps[second_id] == (0, False)
    assert steps[first_id] == (2, True)


def _filled(path: str, token: str) -> str:
    """The path with its parameters filled in: a participant's token where one is
    asked, "1" for ids, "P01" for codes."""

    def value(match: re.Match[str]) -> str:
        name = match.group(1)
        return token if "token" in name else "P01" if name == "code" else "1"

    return re.sub(r"\{(\w+)(?::\w+)?\}", value, path)


def _guarded_routes(app):
    return [
        (path, kind, route) for path, kind, route in routes_of(app) if kind != "mount" and is_guarded(route)
    ]


@pytest.mark.parametrize("carrier", ["nothing", "cookie", "bearer", "query"])
def test_every_guarded_route_refuses_anonymous_and_participant_requests(app, participant_token, carrier):
    client = TestClient(app)
    headers = {"Authorization": f"Bearer {participant_token}"} if carrier == "bearer" else {}
    if carrier == "cookie":
        client.cookies.set(ADMIN_COOKIE, participant_token)
    query = f"?token={participant_token}" if carrier == "query" else ""
    checked, expected = 0, 0
    for path, kind, route in _guarded_routes(app):
        expected += 1 if kind == "websocket" else len(route.methods - {"HEAD"})
        url = _filled(path, participant_token) + query
        if kind == "websocket":
            with pytest.raises(WebSocketDisconnect) as closed, client.websocket_connect(url, headers=headers):
                pass
            assert closed.value.code == 1008, url
            checked += 1
            continue
        for method in sorted(route.methods - {"HEAD"}):
            response = client.request(method, url, headers=headers, follow_redirects=False)
            if path.startswith("/api/"):
                assert response.status_code == 401, (method, url, response.text)
                assert response.json()["detail"].startswith("Log in first")
            else:
                assert response.status_code == 303, (method, url, response.text)
                assert response.headers["location"].startswith("/admin/login?next=")
            checked += 1
    assert checked == expected


@pytest.fixture
def socket_app(database_url):
    """The app with a probe websocket on admin_router: it answers who is logged in."""
    app = create_app(Settings(viewer=False, database_url=database_url))
    router = admin_router()

    @router.websocket("/admin/probe/ws")
    async def probe(websocket: WebSocket, experimenter: CurrentExperimenter) -> None:
        await websocket.accept()
        again = experimenter_of_websocket(websocket)
        await websocket.send_json({"guard": experimenter.name, "helper": again.name if again else None})
        await websocket.close()

    app.include_router(router)
    return app


def test_a_guarded_websocket_opens_for_a_login_from_this_site_only(socket_app, experimenter):
    client = TestClient(socket_app)
    with pytest.raises(WebSocketDisconnect), client.websocket_connect("/admin/probe/ws"):
        pass
    assert log_in(client, experimenter.name, experimenter.password).status_code == 303

    with client.websocket_connect("/admin/probe/ws", headers={"Origin": "http://testserver"}) as socket:
        assert socket.receive_json() == {"guard": "alice", "helper": "alice"}
    with (
        pytest.raises(WebSocketDisconnect) as closed,
        client.websocket_connect("/admin/probe/ws", headers={"Origin": "http://evil.example"}),
    ):
        pass
    assert closed.value.code == 1008


@pytest.mark.parametrize("origin", ["https://testserver", "ftp://testserver", "testserver", "null"])
def test_a_guarded_websocket_refuses_this_host_under_another_scheme(socket_app, experimenter, origin):
    """An origin is scheme, host and port: a page of http://host is not one of https://host
    (where, say, an attacker can inject into a plain-http page of the same name)."""
    client = TestClient(socket_app)  # ws://testserver: the page's origin is http://testserver
    assert log_in(client, experimenter.name, experimenter.password).status_code == 303
    with (
        pytest.raises(WebSocketDisconnect) as closed,
        client.websocket_connect("/admin/probe/ws", headers={"Origin": origin}),
    ):
        pass
    assert closed.value.code == 1008
