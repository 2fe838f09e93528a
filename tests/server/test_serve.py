"""`pointandgo serve` starts a real server on a port; its websockets, as uvicorn runs them."""

import asyncio
import json
import time
import urllib.request

import pytest
import websockets
from websockets.frames import Frame, Opcode

from server.background import running_server

UNKNOWN = "There is no such session: the link may be wrong, or the session ended long ago."


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    log = tmp_path_factory.mktemp("serve") / "server.log"
    # The tests' sessions all come from loopback and outlive their tests: let that one
    # address hold every sandbox place (4 of the default 8).
    environment = {"POINTANDGO_SANDBOX_SESSIONS_PER_ADDRESS": "4"}
    with running_server(log=log, environment=environment) as url:
        yield url, log


def _create(url):
    request = urllib.request.Request(
        f"{url}/api/sessions",
        data=json.dumps({"scene": "rotation", "system": "png"}).encode(),
        headers={"content-type": "application/json"},
    )
    with urllib.request.urlopen(request, timeout=30) as response:
        assert response.status == 201
        return json.loads(response.read())


def test_serve_answers_on_its_port(server):
    url, _ = server
    created = _create(url)
    time.sleep(0.3)
    with urllib.request.urlopen(f"{url}{created['state_url']}", timeout=10) as response:
        state = json.loads(response.read())
    assert state["scene"] == "rotation"
    assert state["t"] > 0.1


async def _close_of(url, subprotocols=None, send=None):
    """The close code and reason the server ends a socket with (the handshake must succeed)."""
    async with websockets.connect(url, subprotocols=subprotocols) as socket:
        if send is not None:
            await send(socket)
        try:
            for _ in range(100):
                await asyncio.wait_for(socket.recv(), timeout=5)
        except websockets.ConnectionClosed as closed:
            received = closed.rcvd  # None: no close frame came
            return (received.code, received.reason) if received else None
    raise AssertionError("the socket stayed open")


@pytest.mark.parametrize(
    ("path", "subprotocols"),
    [("/ws/sessions/{}/input", None), ("/viewer/{}", [websockets.Subprotocol("viser-v1.1.1")])],
    ids=["input", "viewer"],
)
def test_sockets_to_unknown_or_ended_sessions_are_accepted_then_closed(server, path, subprotocols):
    """Issue 8, item 3: refused at the handshake (HTTP 403), the page saw 1006 and
    retried every second, forever."""
    url, _ = server
    ws = url.replace("http", "ws", 1)
    assert asyncio.run(_close_of(ws + path.format("nope"), subprotocols)) == (4404, UNKNOWN)
    token = _create(url)["token"]
    urllib.request.urlopen(urllib.request.Request(f"{url}/api/sessions/{token}", method="DELETE"), timeout=30)
    ended = asyncio.run(_close_of(ws + path.format(token), subprotocols))
    assert ended == (4410, "This session was closed.")


def test_a_binary_frame_closes_with_1003_and_invalid_utf8_with_1007_without_tracebacks(server):
    """uvicorn refuses text that is not UTF-8 itself (1007, the code for it) before the
    app sees it; the server logs one line for it, not a traceback."""
    url, log = server
    input_url = url.replace("http", "ws", 1) + _create(url)["input_url"]

    async def binary(socket):
        await socket.send(b'{"type": "input", "axes": [0, 1, 0]}')

    async def not_utf8(socket):
        socket.protocol.send_frame(Frame(Opcode.TEXT, b'{"type": "\xff\xfe"}'))
        socket.send_data()

    assert asyncio.run(_close_of(input_url, send=binary)) == (
        1003,
        "This socket takes JSON text messages only.",
    )
    assert asyncio.run(_close_of(input_url, send=not_utf8))[0] == 1007
    time.sleep(0.2)
    written = log.read_text()
    assert "Invalid UTF-8" in written
    assert "Traceback" not in written


def test_a_view_open_when_its_session_is_deleted_is_told_why(server):
    url, _ = server
    token = _create(url)["token"]
    viewer_url = url.replace("http", "ws", 1) + f"/viewer/{token}"

    async def delete_once_it_shows(socket):
        await asyncio.wait_for(socket.recv(), timeout=10)  # the scene has come
        request = urllib.request.Request(f"{url}/api/sessions/{token}", method="DELETE")
        await asyncio.to_thread(urllib.request.urlopen, request, timeout=30)

    closed = asyncio.run(
        _close_of(viewer_url, [websockets.Subprotocol("viser-v1.1.1")], send=delete_once_it_shows)
    )
    assert closed == (4410, "This session was closed.")
