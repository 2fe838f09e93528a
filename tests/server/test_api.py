"""The live-session API and the input websocket, through FastAPI's TestClient."""

import json
import os
import signal
import time

import pytest
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from server.app import create_app

STATE_FIELDS = {"t", "mode", "mode_switches", "q", "pinch_pos", "pinch_quat", "flange_pos", "wrist_center"}
STATE_FIELDS |= {"x2", "z3", "gripper", "success", "progress", "real_time_factor", "scene", "system"}


@pytest.fixture
def client(settings):
    with TestClient(create_app(settings)) as test_client:
        yield test_client


@pytest.fixture
def session(client):
    response = client.post("/api/sessions", json={"scene": "cabinet", "system": "png", "seed": 2})
    assert response.status_code == 201
    return response.json()


def _next(websocket, kind):
    """The next message of a kind (HUD updates arrive in between)."""
    for _ in range(100):
        message = websocket.receive_json()
        if message["type"] == kind:
            return message
    raise AssertionError(f"no {kind} message")


def test_state_has_the_drive_fields_and_the_real_time_factor(client, session):
    time.sleep(0.3)
    state = client.get(session["state_url"]).json()
    assert set(state) >= STATE_FIELDS
    assert state["scene"] == "cabinet"
    assert state["t"] > 0.1
    assert 0.5 < state["real_time_factor"] < 1.5


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ({"scene": "kitchen", "system": "png"}, "valid scenes"),
        ({"scene": "banana", "system": "scl"}, "valid systems"),
    ],
)
def test_bad_names_are_refused_with_the_valid_ones(client, body, message):
    response = client.post("/api/sessions", json=body)
    assert response.status_code == 422
    assert message in response.json()["detail"]


def test_bad_bodies_are_refused(client):
    assert client.post("/api/sessions", json={"scene": "banana"}).status_code == 422
    assert client.post("/api/sessions", json={"scene": "banana", "system": "png", "x": 1}).status_code == 422
    assert (
        client.post("/api/sessions", json={"scene": "banana", "system": "png", "seed": -1}).status_code == 422
    )


def test_at_most_max_sessions(client):
    for _ in range(3):
        assert (
            client.post("/api/sessions", json={"scene": "rotation", "system": "cartesian"}).status_code == 201
        )
    response = client.post("/api/sessions", json={"scene": "rotation", "system": "cartesian"})
    assert response.status_code == 503
    assert "at most 3" in response.json()["detail"]


def test_reset_and_close(client, session):
    time.sleep(0.3)
    token = session["token"]
    state = client.post(f"/api/sessions/{token}/reset", json={"seed": 5}).json()
    assert state["t"] < 0.1
    assert client.delete(f"/api/sessions/{token}").status_code == 204
    assert client.get(session["state_url"]).status_code == 404
    assert client.delete(f"/api/sessions/{token}").status_code == 404


@pytest.mark.parametrize("sending", [True, False], ids=["page sending input", "silent page"])
def test_a_session_whose_process_died_is_gone_and_says_so(client, session, sending):
    token = session["token"]
    with client.websocket_connect(session["input_url"]) as websocket:
        _next(websocket, "hud")
        os.kill(client.app.state.sessions.get(token).pid, signal.SIGKILL)
        with pytest.raises(WebSocketDisconnect) as closed:
            _stay_connected(websocket, seconds=3, send_input=sending)
    assert closed.value.code == 4410
    assert "has ended" in closed.value.reason
    response = client.get(session["state_url"])
    assert response.status_code == 410
    assert "exit code -9" in response.json()["detail"]
    assert client.get(session["state_url"]).status_code == 404, "then it is forgotten"


def _stay_connected(websocket, seconds, send_input=True):
    """Read the HUD (and send input at about 50 Hz, if asked) for a while, or until
    the socket closes."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if send_input:
            websocket.send_text(json.dumps({"type": "input", "axes": [0, 0, 0]}))
        _next(websocket, "hud")
        time.sleep(0.02)


def test_unknown_token(client):
    assert client.get("/api/sessions/nope/state").status_code == 404
    with pytest.raises(WebSocketDisconnect) as closed, client.websocket_connect("/ws/sessions/nope/input"):
        pass
    assert closed.value.code == 4404


def test_input_moves_the_arm_and_the_hud_reports_the_mode(client, session):
    start = client.get(session["state_url"]).json()["pinch_pos"]
    with client.websocket_connect(session["input_url"]) as websocket:
        for _ in range(30):  # 0.3 s of forward at about 100 Hz
            websocket.send_text(json.dumps({"type": "input", "axes": [0, 1, 0]}))
            time.sleep(0.01)
        websocket.send_text(json.dumps({"type": "input", "axes": [0, 0, 0], "buttons": ["mode"]}))
        websocket.send_text(json.dumps({"type": "input", "axes": [0, 0, 0]}))
        deadline = time.monotonic() + 2
        while time.monotonic() < deadline:
            hud = _next(websocket, "hud")
            if hud["mode"] == "rotation":
                break
        assert hud["mode"] == "rotation"
        assert hud["mode_switches"] == 1
    moved = client.get(session["state_url"]).json()["pinch_pos"]
    assert sum((a - b) ** 2 for a, b in zip(moved, start, strict=True)) ** 0.5 > 0.01


@pytest.mark.parametrize(
    ("text", "detail"),
    [
        ('{"type": "input", "axes": [0, "fast", 0]}', "axes.1"),
        ('{"type": "input", "axes": [0, 1.5, 0]}', "axes.1"),
        ('{"type": "input", "axes": [0, NaN, 0]}', "axes.1"),
        ('{"type": "input", "axes": [0, 0]}', "axes"),
        ('{"type": "input", "axes": [0, 0, 0], "buttons": ["fire"]}', "buttons.0"),
        ('{"type": "input", "axes": [0, 0, 0], "extra": 1}', "extra"),
        ('{"type": "teleport"}', "type"),
        ("not json", "message"),
        ('{"type": "input", "axes": [0, 0, 0], "pad": "' + "x" * 5000 + '"}', "at most 4096"),
    ],
)
def test_bad_messages_get_an_error_and_change_nothing(client, session, text, detail):
    with client.websocket_connect(session["input_url"]) as websocket:
        websocket.send_text(text)
        error = _next(websocket, "error")
        assert detail in error["detail"]
        # the connection and the session survive: a good message still works
        websocket.send_text(json.dumps({"type": "input", "axes": [0, 0, 0], "buttons": ["mode"]}))
        deadline = time.monotonic() + 2
        while _next(websocket, "hud")["mode_switches"] != 1:
            assert time.monotonic() < deadline
    assert client.get(session["state_url"]).json()["mode_switches"] == 1


def test_idle_sessions_are_closed(client, session):
    sessions = client.app.state.sessions
    assert sessions.close_idle(time.monotonic() + 30) == []
    assert sessions.close_idle(time.monotonic() + 61) == [session["token"]]
    assert client.get(session["state_url"]).status_code == 404
