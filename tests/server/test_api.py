"""The live-session API and the input websocket, through FastAPI's TestClient."""

import json
import os
import signal
import threading
import time

import numpy as np
import pytest
from starlette.websockets import WebSocketDisconnect

from server.live.errors import sandbox_full
from tests.server.sockets import next_message, stay_connected

STATE_FIELDS = {"t", "mode", "mode_switches", "q", "pinch_pos", "pinch_quat", "flange_pos", "wrist_center"}
STATE_FIELDS |= {"x2", "z3", "gripper", "success", "progress", "real_time_factor", "scene", "system"}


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
        ({"scene": "banana", "system": "pgn"}, "valid systems: cartesian, png, png-vel, scl"),
        ({"scene": "rotation", "system": "scl"}, "only in the scenes banana, cereal, cabinet, practice"),
        ({"scene": "banana", "system": "scl", "modes": ["rotation"]}, "scl has no modes to restrict"),
    ],
)
def test_bad_names_are_refused_with_the_valid_ones(client, body, message):
    response = client.post("/api/sessions", json=body)
    assert response.status_code == 422
    assert message in response.json()["detail"]


def test_scl_runs_where_it_has_weights_in_its_one_mode_and_its_page_has_no_mode_key(client):
    response = client.post("/api/sessions", json={"scene": "banana", "system": "scl"})
    assert response.status_code == 201, response.text
    created = response.json()
    state = client.get(created["state_url"]).json()
    assert (state["system"], state["mode"], state["mode_switches"]) == ("scl", "scl", 0)
    page = client.get(f"/live/{created['token']}").text
    assert 'data-mode-count="1"' in page  # web/static/live.js: no mode key nor mode rows
    png = client.post("/api/sessions", json={"scene": "banana", "system": "png"}).json()
    assert 'data-mode-count="2"' in client.get(f"/live/{png['token']}").text
    for token in (created["token"], png["token"]):
        assert client.delete(f"/api/sessions/{token}").status_code == 204


def test_bad_bodies_are_refused(client):
    assert client.post("/api/sessions", json={"scene": "banana"}).status_code == 422
    assert client.post("/api/sessions", json={"scene": "banana", "system": "png", "x": 1}).status_code == 422
    assert (
        client.post("/api/sessions", json={"scene": "banana", "system": "png", "seed": -1}).status_code == 422
    )


def test_at_most_the_sandboxs_places_even_when_asked_at_once(client):
    """Sessions still starting count: six asked at once from six threads, with room for
    two in the sandbox (conftest), and exactly two start."""
    codes, details = [], []
    start = threading.Barrier(6)

    def ask():
        start.wait()
        response = client.post("/api/sessions", json={"scene": "rotation", "system": "cartesian"})
        codes.append(response.status_code)
        details.append(response.json())

    askers = [threading.Thread(target=ask) for _ in range(6)]
    for asker in askers:
        asker.start()
    for asker in askers:
        asker.join(timeout=60)
    assert sorted(codes) == [201] * 2 + [503] * 4
    assert len(client.app.state.sessions) == 2
    refused = [d["detail"] for d, code in zip(details, codes, strict=True) if code == 503]
    assert all(detail == sandbox_full(2) for detail in refused)


def test_reset_and_close(client, session):
    time.sleep(0.3)
    token = session["token"]
    state = client.post(f"/api/sessions/{token}/reset", json={"seed": 5}).json()
    assert state["t"] < 0.1
    assert client.delete(f"/api/sessions/{token}").status_code == 204
    for _ in range(2):  # and it stays ended, with the reason, for later requests
        ended = client.get(session["state_url"])
        assert ended.status_code == 410
        assert ended.json()["detail"] == "This session was closed."
    assert client.delete(f"/api/sessions/{token}").status_code == 410


def test_a_reset_uses_its_seed(client, session):
    """The seed picks the start pose's noise (±20° on joints 5 and 6, any joint 7): the
    same seed gives the same start, another seed another one."""
    reset_url = f"/api/sessions/{session['token']}/reset"
    first = np.array(client.post(reset_url, json={"seed": 11}).json()["q"])
    again = np.array(client.post(reset_url, json={"seed": 11}).json()["q"])
    other = np.array(client.post(reset_url, json={"seed": 12}).json()["q"])
    np.testing.assert_allclose(again, first, atol=1e-9)  # the start pose itself, before any tick
    assert np.abs(other - first).max() > 0.01


@pytest.mark.parametrize("sending", [True, False], ids=["page sending input", "silent page"])
def test_a_session_whose_process_died_is_gone_and_says_so(client, session, sending):
    token = session["token"]
    with client.websocket_connect(session["input_url"]) as websocket:
        next_message(websocket, "hud")
        os.kill(client.app.state.sessions.get(token).pid, signal.SIGKILL)
        with pytest.raises(WebSocketDisconnect) as closed:
            stay_connected(websocket, seconds=3, send_input=sending)
    assert closed.value.code == 4410
    assert closed.value.reason == "The simulation stopped unexpectedly."
    for _ in range(2):  # it is dropped, and remembered as ended
        response = client.get(session["state_url"])
        assert response.status_code == 410
        assert response.json()["detail"] == "The simulation stopped unexpectedly."


def test_unknown_token(client):
    assert client.get("/api/sessions/nope/state").status_code == 404
    with (
        client.websocket_connect("/ws/sessions/nope/input") as websocket,  # accepted, then closed
        pytest.raises(WebSocketDisconnect) as closed,
    ):
        websocket.receive_json()
    assert closed.value.code == 4404
    assert "no such session" in closed.value.reason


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
            hud = next_message(websocket, "hud")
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
        ('{"type": "input", "axes": [0, 0, 0], "extra": 1}', "not allowed"),
        ('{"type": "input", "axes": ["0.5", "0", "0"]}', "axes.0: Input should be a valid number"),
        ('{"type": "input", "axes": [true, false, true]}', "axes.0: Input should be a valid number"),
        ('{"type": "reset", "seed": "7"}', "seed: Input should be a valid integer"),
        ('{"type": "reset", "seed": 7.0}', "seed: Input should be a valid integer"),
        ('{"type": "reset", "seed": true}', "seed: Input should be a valid integer"),
        ('{"type": "reset", "seed": NaN}', "seed: Input should be a valid integer"),
        ('{"type": "client", "send_hz": "60", "view_reduced": false}', "send_hz"),
        ('{"type": "client", "send_hz": Infinity, "view_reduced": false}', "send_hz"),
        ('{"type": "client", "send_hz": 60, "view_reduced": "no"}', "view_reduced"),
        ('{"type": "teleport"}', "type"),
        ("not json", "message"),
        ('{"type": "input", "axes": [0, 0, 0], "pad": "' + "x" * 5000 + '"}', "at most 4096 bytes"),
        # bytes, not characters: 2,100 "é" are 4,200 bytes in UTF-8
        ('{"type": "input", "axes": [0, 0, 0], "pad": "' + "é" * 2100 + '"}', "at most 4096 bytes"),
        ('{"type": "' + "x" * 3000 + '"}', "type: should be one of"),
    ],
)
def test_bad_messages_get_an_error_and_change_nothing(client, session, text, detail):
    start = client.get(session["state_url"]).json()["q"]
    with client.websocket_connect(session["input_url"]) as websocket:
        websocket.send_text(text)
        error = next_message(websocket, "error")
        assert detail in error["detail"]
        assert len(error["detail"]) < 400, "short (at most 5 problems): the input is never echoed"
        time.sleep(0.2)  # the arm holds (a strict reading moved it)
        assert np.abs(np.array(client.get(session["state_url"]).json()["q"]) - start).max() < 1e-3
        # the connection and the session survive: a good message still works
        websocket.send_text(json.dumps({"type": "input", "axes": [0, 0, 0], "buttons": ["mode"]}))
        deadline = time.monotonic() + 2
        while next_message(websocket, "hud")["mode_switches"] != 1:
            assert time.monotonic() < deadline
    assert client.get(session["state_url"]).json()["mode_switches"] == 1


def test_idle_sessions_are_closed_and_their_page_told_why(client, session):
    sessions = client.app.state.sessions
    with client.websocket_connect(session["input_url"]) as websocket:
        next_message(websocket, "hud")
        assert sessions.close_idle(time.monotonic() + 30) == []
        assert sessions.close_idle(time.monotonic() + 61) == [session["token"]]
        with pytest.raises(WebSocketDisconnect) as closed:
            stay_connected(websocket, seconds=3, send_input=False)
    assert closed.value.code == 4410
    assert closed.value.reason == "This session was closed after 60 s without input."
    ended = client.get(session["state_url"])
    assert ended.status_code == 410
    assert ended.json()["detail"] == "This session was closed after 60 s without input."
