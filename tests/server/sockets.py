"""Reading a live session's input websocket in tests."""

import json
import time

from starlette.websockets import WebSocketDisconnect


def next_message(websocket, kind):
    """The next message of a kind (HUD updates arrive in between)."""
    for _ in range(100):
        message = websocket.receive_json()
        if message["type"] == kind:
            return message
    raise AssertionError(f"no {kind} message")


def stay_connected(websocket, seconds, send_input=True):
    """Read the HUD (and send input at about 50 Hz, if asked) for a while, or until
    the socket closes."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if send_input:
            websocket.send_text(json.dumps({"type": "input", "axes": [0, 0, 0]}))
        next_message(websocket, "hud")
        time.sleep(0.02)


def close_of(websocket, most=100):
    """How the server closes the socket (WebSocketDisconnect: its code and reason),
    reading what comes before it (the HUD)."""
    try:
        for _ in range(most):
            websocket.receive_json()
    except WebSocketDisconnect as closed:
        return closed
    raise AssertionError(f"still open after {most} messages")
