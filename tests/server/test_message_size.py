"""The input socket's size limit counts UTF-8 bytes, not characters (issue 17, item 25),
to the byte: at ``max_message_bytes`` a message is read, one byte over it is refused
whatever its number of characters. (The viewer relay takes no text: binary viser
messages only, under its own VIEW_ONLY_MAX_BYTES.)"""

import json
import time

from fastapi.testclient import TestClient

from server.settings import Settings
from server.webapp.app import create_app
from tests.server.sockets import next_message

LIMIT_BYTES = 256
"""The smallest limit the settings take, so that a message can be made to fit it exactly."""


def _padded(message: dict, size_bytes: int, pad: str) -> str:
    """``message`` as JSON, padded to ``size_bytes`` UTF-8 bytes: with ``pad`` (spaces keep
    it valid JSON; a string field of another character makes it a field not allowed)."""
    if pad == " ":
        text = json.dumps(message)
        return text + " " * (size_bytes - len(text.encode()))
    text = json.dumps({**message, "pad": ""}, ensure_ascii=False)
    many, rest = divmod(size_bytes - len(text.encode()), len(pad.encode()))
    return text.replace('"pad": ""', '"pad": "' + pad * many + "x" * rest + '"')


def test_a_message_is_measured_in_utf8_bytes_to_the_byte():
    settings = Settings(viewer=False, max_sessions=2, max_message_bytes=LIMIT_BYTES)
    with TestClient(create_app(settings)) as client:
        created = client.post("/api/sessions", json={"scene": "rotation", "system": "png"}).json()
        with client.websocket_connect(created["input_url"]) as socket:
            over = _padded({"type": "input", "axes": [0, 0, 0]}, LIMIT_BYTES + 2, "é")  # 2 bytes each
            assert len(over) < LIMIT_BYTES < len(over.encode()), "over in bytes, under in characters"
            socket.send_text(over)
            refused = next_message(socket, "error")["detail"]
            assert refused == f"message of {LIMIT_BYTES + 2} bytes refused: at most {LIMIT_BYTES} bytes"
            three_byte = _padded({"type": "input", "axes": [0, 0, 0]}, LIMIT_BYTES + 3, "€")
            socket.send_text(three_byte)
            assert next_message(socket, "error")["detail"].startswith(f"message of {LIMIT_BYTES + 3} bytes")
            at_limit = _padded({"type": "input", "axes": [0, 0, 0], "buttons": ["mode"]}, LIMIT_BYTES, " ")
            assert len(at_limit.encode()) == LIMIT_BYTES
            socket.send_text(at_limit)
            deadline = time.monotonic() + 5.0
            while (hud := next_message(socket, "hud"))["mode_switches"] != 1:
                assert time.monotonic() < deadline, "a message of exactly the limit is taken"
            assert hud["mode"] == "rotation"
