"""The sandbox on a public server (issue 17, item 5): on in development and off in
production unless asked for; its sessions take at most their share of the places
(a study's participant can always start a trial), a few per client address, for a
lifetime at most, and a session only read (its state, its HUD) closes as idle.

Real registry, real sessions (no view), through the HTTP API and the input socket."""

from __future__ import annotations

import json
import time

import pytest
from fastapi.testclient import TestClient
from sqlmodel import Session

from controllers import SYSTEM_NAMES
from server.client_address import address_key
from server.live.errors import closed_at_lifetime, closed_idle, sandbox_full, too_many_from_address
from server.settings import Settings
from server.webapp.app import create_app
from study.participants.enrolment import create_study
from tests.lab import LAB_CONTACT
from tests.server.sockets import close_of, stay_connected
from tests.server.test_participant_api import _at_step, short_preset

SANDBOX = {"scene": "rotation", "system": "png"}
PRODUCTION_KEY = "k" * 43


def _open(client):
    return client.post("/api/sessions", json=SANDBOX)


def _from(client, host):
    """A client of the same app at another address (its lifespan is ``client``'s)."""
    return TestClient(client.app, client=(host, 40000))


def test_the_sandbox_is_on_in_development_and_off_in_production_unless_asked_for(monkeypatch):
    monkeypatch.delenv("POINTANDGO_SANDBOX", raising=False)
    assert Settings(environment="development").sandbox is True
    assert Settings(environment="production", secret_key=PRODUCTION_KEY).sandbox is False
    assert Settings(environment="production", secret_key=PRODUCTION_KEY, sandbox=True).sandbox is True
    assert Settings(environment="development", sandbox=False).sandbox is False
    monkeypatch.setenv("POINTANDGO_ENVIRONMENT", "production")
    monkeypatch.setenv("POINTANDGO_SECRET_KEY", PRODUCTION_KEY)
    assert Settings().sandbox is False
    monkeypatch.setenv("POINTANDGO_SANDBOX", "true")
    assert Settings().sandbox is True


def test_serve_says_whether_the_sandbox_is_on_and_why():
    assert (
        Settings(environment="development")
        .sandbox_summary()
        .startswith("sandbox on (the default in development")
    )
    production = Settings(environment="production", secret_key=PRODUCTION_KEY)
    assert production.sandbox_summary().startswith("sandbox off (the default in production")
    asked = Settings(environment="production", secret_key=PRODUCTION_KEY, sandbox=True)
    assert asked.sandbox_summary().startswith("sandbox on (POINTANDGO_SANDBOX=true)")


@pytest.mark.parametrize(("most", "share"), [(1, 0.9), (2, 0.5), (8, 0.99), (64, 0.5)])
def test_the_sandbox_never_has_the_last_place(most, share):
    assert Settings(max_sessions=most, sandbox_share=share).sandbox_max_sessions < most
    with pytest.raises(ValueError, match="sandbox_share"):
        Settings(sandbox_share=1.0)


def test_an_ipv6_client_is_counted_by_its_64():
    assert address_key("2001:db8:1:2::a") == address_key("2001:db8:1:2:ffff::1") == "2001:db8:1:2::/64"
    assert address_key("2001:db8:1:3::a") != address_key("2001:db8:1:2::a")
    assert address_key("::ffff:198.51.100.7") == address_key("198.51.100.7") == "198.51.100.7"


def test_one_address_holds_at_most_its_number_of_sandbox_sessions():
    settings = Settings(viewer=False, max_sessions=6, sandbox_share=0.5, sandbox_sessions_per_address=2)
    with TestClient(create_app(settings)) as client:
        one = _from(client, "2001:db8:5:6::1")
        same_64 = _from(client, "2001:db8:5:6::99")
        assert [_open(one).status_code, _open(same_64).status_code] == [201, 201]
        refused = _open(one)
        assert refused.status_code == 429
        assert refused.json()["detail"] == too_many_from_address(2)
        assert _open(same_64).status_code == 429, "one subscriber's /64 is one address"
        assert _open(_from(client, "198.51.100.7")).status_code == 201, "another address still may"
        assert len(client.app.state.sessions) == 3


def test_a_full_sandbox_leaves_a_study_trial_its_place(database_url, engine, tmp_path):
    """Eight requests a minute from eight addresses held every place: participants got
    "The server is busy"."""
    with Session(engine) as db:
        _, (participant,) = create_study(
            db, short_preset(tmp_path), 1, contact=LAB_CONTACT, known_systems=SYSTEM_NAMES, seed=5
        )
        token = participant.token
    _at_step(engine, token, "b1-trial-1")
    settings = Settings(
        viewer=False,
        database_url=database_url,
        max_sessions=3,
        sandbox_share=0.7,
        sandbox_sessions_per_address=1,
    )
    with TestClient(create_app(settings)) as client:
        opened = [_open(_from(client, f"203.0.113.{n}")).status_code for n in range(1, 4)]
        assert opened == [201, 201, 503], "the sandbox's share is 2 of 3"
        full = _open(_from(client, "203.0.113.9"))
        assert full.json()["detail"] == sandbox_full(2)
        started = client.post(f"/api/p/{token}/trial")
        assert started.status_code == 200, started.text
        assert client.get(f"/api/p/{token}/trial").json()["live"] is True
        assert len(client.app.state.sessions) == 3


def test_a_sandbox_session_is_closed_at_its_lifetime_and_its_page_is_told_why():
    lifetime_s = 1.0
    settings = Settings(viewer=False, max_sessions=2, sandbox_session_lifetime_s=lifetime_s)
    with TestClient(create_app(settings)) as client:
        created = _open(client).json()
        with client.websocket_connect(created["input_url"]) as socket:
            stay_connected(socket, lifetime_s + 0.3)  # driven all along: not idle
            assert client.app.state.sessions.close_idle() == [created["token"]]
            closed = close_of(socket)
        assert (closed.code, closed.reason) == (4410, closed_at_lifetime(lifetime_s))
        ended = client.get(created["state_url"])
        assert (ended.status_code, ended.json()["detail"]) == (410, closed_at_lifetime(lifetime_s))


def test_a_session_kept_only_by_state_reads_is_closed_as_idle():
    idle_s = 1.0
    settings = Settings(viewer=False, max_sessions=4, session_idle_timeout_s=idle_s)
    with TestClient(create_app(settings)) as client:
        read, driven = _open(client).json(), _open(client).json()
        with client.websocket_connect(driven["input_url"]) as socket:
            deadline = time.monotonic() + idle_s + 0.5
            while time.monotonic() < deadline:
                assert client.get(read["state_url"]).status_code == 200
                socket.send_text(json.dumps({"type": "input", "axes": [0, 0, 0]}))
                time.sleep(0.05)
            assert client.app.state.sessions.close_idle() == [read["token"]]
        ended = client.get(read["state_url"])
        assert (ended.status_code, ended.json()["detail"]) == (410, closed_idle(idle_s))
        assert client.get(driven["state_url"]).status_code == 200, "input keeps a session open"


def test_a_hud_read_is_not_input_either():
    idle_s = 1.0
    settings = Settings(viewer=False, max_sessions=2, session_idle_timeout_s=idle_s)
    with TestClient(create_app(settings)) as client:
        created = _open(client).json()
        with client.websocket_connect(created["input_url"]) as socket:
            stay_connected(socket, idle_s + 0.3, send_input=False)
            socket.send_text(json.dumps({"type": "client", "send_hz": 60, "view_reduced": False}))
            stay_connected(socket, 0.2, send_input=False)
            assert client.app.state.sessions.close_idle() == [created["token"]]
            closed = close_of(socket)
        assert (closed.code, closed.reason) == (4410, closed_idle(idle_s))


def test_a_study_trials_session_is_not_closed_as_idle(database_url, engine, tmp_path):
    """A trial ends by its own rules (its time limit, its page away for the grace)."""
    with Session(engine) as db:
        _, (participant,) = create_study(
            db, short_preset(tmp_path), 1, contact=LAB_CONTACT, known_systems=SYSTEM_NAMES, seed=5
        )
        token = participant.token
    _at_step(engine, token, "b1-tutorial")
    idle_s = 0.5
    settings = Settings(
        viewer=False, database_url=database_url, max_sessions=2, session_idle_timeout_s=idle_s
    )
    with TestClient(create_app(settings)) as client:
        assert client.post(f"/api/p/{token}/trial").status_code == 200
        time.sleep(idle_s + 0.3)
        assert client.app.state.sessions.close_idle() == []
        assert client.get(f"/api/p/{token}/trial").json()["live"] is True
