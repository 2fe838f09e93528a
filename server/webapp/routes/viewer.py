"""Each live session's 3D view: viser's client page, and its websocket relayed to the
session's own viser server on loopback (one public port; each participant sees only
their own scene).

The relay is view-only, for the participant's own view as for an experimenter's (one
spectating a trial, or watching a replay): of what a browser's viser client sends,
only its camera goes to viser (:data:`VIEW_ONLY_MESSAGES`), which keeps it per
client. Everything else the client can send is dropped: none of it is needed to see
the scene, and some of it acts on the server (a share-link request makes viser open
a public tunnel to the view; a GUI update, a click or an upload runs callbacks).
"""

from __future__ import annotations

import asyncio
import contextlib
from pathlib import Path

import msgspec
import viser
import websockets
from fastapi import APIRouter, HTTPException, WebSocket, WebSocketDisconnect, status
from fastapi.responses import HTMLResponse

from server.live.errors import SessionError
from server.webapp.deps import SessionDep
from server.webapp.routes.input_socket import CLOSE_SESSION_ENDED, Closing, close_with, closing_for

router = APIRouter(tags=["viewer"])

CLIENT_PAGE = Path(viser.__file__).parent / "client" / "build" / "index.html"
"""viser's built client: one self-contained page that connects to ?websocket=."""
SUBPROTOCOL_PREFIX = "viser-v"
CLOSE_NO_VIEWER = 4404
NO_VIEWER = "This server runs without a 3D view."
VIEW_ONLY_MESSAGES = frozenset({"ViewerCameraMessage"})
"""What a browser's viser client may send on: its camera, which viser keeps per client
(viser 1.1.1's client also sends clicks, pointer and drag events, GUI updates, file
uploads and share-link requests: each could act on the server, so none goes through)."""
VIEW_ONLY_MAX_BYTES = 4096
"""A camera message is about 200 bytes (msgpack); anything larger is dropped unread."""


def client_page() -> HTMLResponse:
    return HTMLResponse(CLIENT_PAGE.read_text())


@router.get("/viewer/{token}/", response_class=HTMLResponse)
def viewer_page(session: SessionDep) -> HTMLResponse:
    if session.viewer_port is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, NO_VIEWER)
    return client_page()


async def accept_viewer(websocket: WebSocket) -> str | None:
    """Accept the browser's socket with viser's subprotocol (the one it offers); the protocol."""
    offered = websocket.scope.get("subprotocols", [])
    protocol = next((p for p in offered if p.startswith(SUBPROTOCOL_PREFIX)), None)
    await websocket.accept(subprotocol=protocol)
    return protocol


@router.websocket("/viewer/{token}/ws")
async def viewer_socket(websocket: WebSocket, token: str) -> None:
    """Accepted first, always: a view of a session that does not exist or has ended is
    then closed with the input socket's codes and reasons (never refused at the handshake)."""
    protocol = await accept_viewer(websocket)
    try:
        session = websocket.app.state.sessions.get(token)
    except SessionError as error:
        await close_with(websocket, closing_for(error))
        return
    if session.viewer_port is None:
        await websocket.close(code=CLOSE_NO_VIEWER, reason=NO_VIEWER)
        return
    if not await relay(websocket, session.viewer_port, protocol):
        await websocket.close(code=CLOSE_SESSION_ENDED, reason=str(session.ended_error()))
        return
    if session.ended:  # its view went with it: tell the page why, as the input socket does
        await close_with(websocket, closing_for(session.ended_error()))


async def watch(websocket: WebSocket, protocol: str | None, viewer_port: int | None, ended: Closing) -> None:
    """An experimenter's view of a viser server (a live trial's, a replay's): relayed until
    it ends, then the socket is closed with ``ended``; closed at once without a view."""
    if viewer_port is None:
        await websocket.close(code=CLOSE_NO_VIEWER, reason=NO_VIEWER)
        return
    await relay(websocket, viewer_port, protocol)
    await close_with(websocket, ended)


async def relay(websocket: WebSocket, viewer_port: int, protocol: str | None) -> bool:
    """Relay an accepted browser socket and the viser server on ``viewer_port``, view-only,
    until either side ends. False if the viser server could not be reached (its process
    has just ended); the caller closes the browser's socket."""
    protocols = [websockets.Subprotocol(protocol)] if protocol else None
    # No compression on the loopback leg: viser would deflate each frame only for
    # the relay to inflate it again on the same machine (the browser leg keeps it).
    try:
        upstream = await websockets.connect(
            f"ws://127.0.0.1:{viewer_port}", subprotocols=protocols, max_size=None, compression=None
        )
    except (OSError, websockets.InvalidHandshake):
        return False
    async with upstream:
        relays = [
            asyncio.create_task(_to_browser(upstream, websocket)),
            asyncio.create_task(forward_view_only(websocket, upstream)),
        ]
        _, pending = await asyncio.wait(relays, return_when=asyncio.FIRST_COMPLETED)
        for task in pending:
            task.cancel()
            with contextlib.suppress(
                asyncio.CancelledError, WebSocketDisconnect, websockets.ConnectionClosed
            ):
                await task
    return True


async def _to_browser(upstream: websockets.ClientConnection, websocket: WebSocket) -> None:
    with contextlib.suppress(websockets.ConnectionClosed, WebSocketDisconnect, RuntimeError):
        async for message in upstream:
            if isinstance(message, bytes):
                await websocket.send_bytes(message)
            else:
                await websocket.send_text(message)


async def forward_view_only(websocket: WebSocket, upstream: websockets.ClientConnection) -> None:
    """Only :data:`VIEW_ONLY_MESSAGES` go to viser."""
    with contextlib.suppress(websockets.ConnectionClosed, WebSocketDisconnect):
        while True:
            message = await websocket.receive()
            if message["type"] == "websocket.disconnect":
                return
            data = message.get("bytes")
            if data is not None and view_only_message(data):
                await upstream.send(data)


def view_only_message(data: bytes) -> bool:
    """Whether a viser client's message (msgpack, with its ``type``) may go to viser."""
    if len(data) > VIEW_ONLY_MAX_BYTES:
        return False
    try:
        decoded = msgspec.msgpack.decode(data)
    except msgspec.DecodeError:
        return False
    return isinstance(decoded, dict) and decoded.get("type") in VIEW_ONLY_MESSAGES
