"""Each live session's 3D view: viser's client page, and its websocket relayed to the
session's own viser server on loopback (one public port; each participant sees only
their own scene)."""

from __future__ import annotations

import asyncio
import contextlib
from pathlib import Path

import viser
import websockets
from fastapi import APIRouter, HTTPException, WebSocket, WebSocketDisconnect, status
from fastapi.responses import HTMLResponse

from server.live.errors import SessionError
from server.webapp.deps import SessionDep
from server.webapp.routes.input_socket import CLOSE_SESSION_ENDED, close_with, closing_for

router = APIRouter(tags=["viewer"])

CLIENT_PAGE = Path(viser.__file__).parent / "client" / "build" / "index.html"
"""viser's built client: one self-contained page that connects to ?websocket=."""
SUBPROTOCOL_PREFIX = "viser-v"
CLOSE_NO_VIEWER = 4404
NO_VIEWER = "This server runs without a 3D view."


@router.get("/viewer/{token}/", response_class=HTMLResponse)
def viewer_page(session: SessionDep) -> HTMLResponse:
    if session.viewer_port is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, NO_VIEWER)
    return HTMLResponse(CLIENT_PAGE.read_text())


@router.websocket("/viewer/{token}/ws")
async def viewer_socket(websocket: WebSocket, token: str) -> None:
    """Accepted first, always: a view of a session that does not exist or has ended is
    then closed with the input socket's codes and reasons (never refused at the handshake)."""
    offered = websocket.scope.get("subprotocols", [])
    protocol = next((p for p in offered if p.startswith(SUBPROTOCOL_PREFIX)), None)
    await websocket.accept(subprotocol=protocol)
    try:
        session = websocket.app.state.sessions.get(token)
    except SessionError as error:
        await close_with(websocket, closing_for(error))
        return
    if session.viewer_port is None:
        await websocket.close(code=CLOSE_NO_VIEWER, reason=NO_VIEWER)
        return
    upstream_url = f"ws://127.0.0.1:{session.viewer_port}"
    protocols = [websockets.Subprotocol(protocol)] if protocol else None
    # No compression on the loopback leg: viser would deflate each frame only for
    # the relay to inflate it again on the same machine (the browser leg keeps it).
    try:
        upstream = await websockets.connect(
            upstream_url, subprotocols=protocols, max_size=None, compression=None
        )
    except (OSError, websockets.InvalidHandshake):  # the session's process has just ended
        await websocket.close(code=CLOSE_SESSION_ENDED, reason=str(session.ended_error()))
        return
    async with upstream:
        relays = [
            asyncio.create_task(_to_browser(upstream, websocket)),
            asyncio.create_task(_to_viser(websocket, upstream)),
        ]
        _, pending = await asyncio.wait(relays, return_when=asyncio.FIRST_COMPLETED)
        for task in pending:
            task.cancel()
            with contextlib.suppress(
                asyncio.CancelledError, WebSocketDisconnect, websockets.ConnectionClosed
            ):
                await task
    if session.ended:  # its view went with it: tell the page why, as the input socket does
        await close_with(websocket, closing_for(session.ended_error()))


async def _to_browser(upstream: websockets.ClientConnection, websocket: WebSocket) -> None:
    with contextlib.suppress(websockets.ConnectionClosed, WebSocketDisconnect, RuntimeError):
        async for message in upstream:
            if isinstance(message, bytes):
                await websocket.send_bytes(message)
            else:
                await websocket.send_text(message)


async def _to_viser(websocket: WebSocket, upstream: websockets.ClientConnection) -> None:
    with contextlib.suppress(websockets.ConnectionClosed, WebSocketDisconnect):
        while True:
            message = await websocket.receive()
            if message["type"] == "websocket.disconnect":
                return
            if message.get("bytes") is not None:
                await upstream.send(message["bytes"])
            elif message.get("text") is not None:
                await upstream.send(message["text"])
