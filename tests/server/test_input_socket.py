"""The input websocket: bursts, one driver at a time, what it refuses, what the HUD
and the state say."""

import json
import time

import numpy as np

from server.live.client_report import MAX_REPORT_GAP_S, REPORT_INTERVAL_S
from tests.server.sockets import close_of, next_message
from tests.waiting import until

HUD_FIELDS = {"type", "t", "system", "mode", "mode_switches", "success", "input_stale", "real_time_factor"}
HUD_FIELDS |= {"gripper", "gripper_command", "progress", "trial", "instruction"}
HUD_FIELDS |= {"started", "trial_over", "outcome", "time_limit_s", "waits_for_neutral", "held_back_by"}


def _input(axes=(0, 0, 0), buttons=()):
    return json.dumps({"type": "input", "axes": list(axes), "buttons": list(buttons)})


def _state(client, session):
    return client.get(session["state_url"]).json()


def test_a_burst_of_input_keeps_the_session_and_every_press(client, session):
    """Issue 8, item 2: 61 or more valid messages within about 50 ms closed a healthy
    session's socket (4410, "not responding"). Here 300 at once, a press among them."""
    with client.websocket_connect(session["input_url"]) as websocket:
        burst = [_input((0, 1, 0))] * 150 + [_input(buttons=["mode"]), _input()] + [_input((0, 1, 0))] * 150
        for text in burst:
            websocket.send_text(text)
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline:  # the socket stays open and the HUD keeps coming
            hud = next_message(websocket, "hud")
        assert hud["mode_switches"] == 1, "the press and release inside the burst counted once"
        assert hud["mode"] == "rotation"
    assert client.app.state.sessions.get(session["token"]).responding


def test_a_newer_driver_replaces_the_older_which_is_told_why(client, session):
    with (
        client.websocket_connect(session["input_url"]) as first,
        client.websocket_connect(session["input_url"]) as listener,  # sends nothing: drives nothing
    ):
        first.send_text(_input((0, 1, 0)))
        next_message(first, "hud")
        with client.websocket_connect(session["input_url"]) as second:
            second.send_text(_input((0, -1, 0)))
            closed = close_of(first)
            assert closed.code == 4409
            assert closed.reason == "This session is now driven from another page."
            second.send_text(_input(buttons=["mode"]))
            second.send_text(_input())
            until(lambda: _state(client, session)["mode_switches"] == 1)
            assert next_message(second, "hud")["type"] == "hud", "the new driver goes on"
            assert next_message(listener, "hud")["type"] == "hud", "and a HUD listener stays"


def test_a_binary_frame_closes_the_socket_with_1003(client, session):
    with client.websocket_connect(session["input_url"]) as websocket:
        websocket.send_bytes(b'{"type": "input", "axes": [0, 1, 0]}')
        closed = close_of(websocket)
    assert closed.code == 1003
    assert closed.reason == "This socket takes JSON text messages only."
    assert client.get(session["state_url"]).status_code == 200, "the session goes on"


def test_the_hud_has_the_contract_fields(client, session):
    with client.websocket_connect(session["input_url"]) as websocket:
        hud = next_message(websocket, "hud")
    assert set(hud) == HUD_FIELDS
    state = _state(client, session)
    assert hud["instruction"] == state["instruction"]
    assert "door" in hud["instruction"].lower(), "the cabinet task's own words"
    assert hud["gripper_command"] in (0.0, 1.0)
    assert isinstance(hud["progress"], dict)
    assert hud["trial"] == 1, "the session's first trial"
    assert hud["system"] == "png", "the sandbox names its systems"
    assert (hud["trial_over"], hud["outcome"], hud["time_limit_s"]) == (False, None, None), "no study trial"
    assert hud["started"] is True, "the sandbox has no trial clock to wait for"


def test_the_hud_says_while_the_new_mode_waits_for_the_stick_to_be_let_go(client, session):
    """After a mode switch the new mode ignores a stick still tilted until it has been
    back at neutral once (docs/control.md): the HUD says it waits, and stops saying so
    once the stick is let go."""
    with client.websocket_connect(session["input_url"]) as websocket:
        assert next_message(websocket, "hud")["waits_for_neutral"] is False, "no switch yet"
        websocket.send_text(_input((0, 0.6, 0), buttons=["mode"]))
        websocket.send_text(_input((0, 0.6, 0)))  # the tilt held through the switch
        hud = next_message(websocket, "hud")
        while hud["mode_switches"] == 0:
            hud = next_message(websocket, "hud")
        assert hud["waits_for_neutral"] is True
        websocket.send_text(_input())  # let go
        until(lambda: next_message(websocket, "hud")["waits_for_neutral"] is False)


def test_the_state_has_the_instruction_and_the_gripper_command(client, session):
    state = _state(client, session)
    assert state["gripper_command"] == 0.0, "the cabinet starts with the gripper open"
    with client.websocket_connect(session["input_url"]) as websocket:
        websocket.send_text(_input(buttons=["close"]))
        websocket.send_text(_input())
        until(lambda: _state(client, session)["gripper_command"] == 1.0)
    until(lambda: _state(client, session)["gripper"] > 0.5)  # the closure measured follows


def test_the_pages_reports_land_in_the_state(client, session):
    assert _state(client, session)["client"] is None, "no report yet"
    with client.websocket_connect(session["input_url"]) as websocket:
        sent = time.monotonic()
        websocket.send_text(json.dumps({"type": "client", "send_hz": 8.5, "view_reduced": False}))
        until(lambda: (_state(client, session)["client"] or {}).get("send_hz") == 8.5)
        # The session takes one report in this long: the next, sent after it from when the
        # first was seen, is more than that after the first (a fixed wait after sending
        # the first was not, on a loaded machine, and the second was ignored).
        time.sleep(REPORT_INTERVAL_S)
        websocket.send_text(json.dumps({"type": "client", "send_hz": 12.0, "view_reduced": True}))
        until(lambda: (_state(client, session)["client"] or {}).get("send_hz") == 12.0)
        lived = time.monotonic() - sent
        client_state = _state(client, session)["client"]
        assert client_state["view_reduced"] is True
        # slow since the session began (up to MAX_REPORT_GAP_S of it before the first
        # report) and between the two: never less than the wait, nor more than was lived
        assert REPORT_INTERVAL_S <= client_state["slow_s"] <= MAX_REPORT_GAP_S + lived
        websocket.send_text(json.dumps({"type": "reset", "seed": 3}))
        until(lambda: _state(client, session)["client"]["slow_s"] == 0.0)
        assert _state(client, session)["client"]["send_hz"] == 12.0, "the latest report stays"


def test_a_reset_on_the_socket_uses_its_seed(client, session):
    """The same seed through the socket and through the API: the same start pose."""
    token = session["token"]
    expected = np.array(client.post(f"/api/sessions/{token}/reset", json={"seed": 9}).json()["q"])
    other = np.array(client.post(f"/api/sessions/{token}/reset", json={"seed": 10}).json()["q"])
    assert np.abs(other - expected).max() > 0.01, "seeds 9 and 10 start apart"
    time.sleep(0.3)
    with client.websocket_connect(session["input_url"]) as websocket:
        websocket.send_text(json.dumps({"type": "reset", "seed": 9}))
        state = until(lambda: (s := _state(client, session))["t"] < 0.2 and s)
    # the arm holds its start pose under its servos: within 1e-3 rad in the 0.2 s since
    np.testing.assert_allclose(state["q"], expected, atol=1e-3)
