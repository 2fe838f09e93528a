"""Reading a live session's input websocket in tests."""

import json
import time

from starlette.websockets import WebSocketDisconnect

MESSAGE_WAIT_S = 30.0
"""How long a message of a kind may take to come. A bound on the messages read instead
(it was 100) failed on a loaded machine: the HUD's ten updates a second had queued more
than that before the answer while the test was slow to read."""


def next_message(websocket, kind):
    """The next message of a kind (HUD updates arrive in between, ten a second)."""
    deadline = time.monotonic() + MESSAGE_WAIT_S
    while time.monotonic() < deadline:
        message = websocket.receive_json()
        if message["type"] == kind:
            return message
    raise AssertionError(f"no {kind} message in {MESSAGE_WAIT_S:.0f} s")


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
