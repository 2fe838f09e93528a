"""The websocket a browser sends joystick input on, and receives the HUD state on."""

from __future__ import annotations

import asyncio
import contextlib
import time

from fastapi import APIRouter, WebSocket, WebSocketDisconnect
from pydantic import ValidationError

from server.live_session import LiveSession
from server.live_sessions import UnknownSessionError
from server.messages import CLIENT_MESSAGE, InputMessage, describe

router = APIRouter()

HUD_PERIOD_S = 0.1
"""The HUD state goes to the browser ten times a second."""
CLOSE_UNKNOWN_SESSION = 4404


@router.websocket("/ws/sessions/{token}/input")
async def input_socket(websocket: WebSocket, token: str) -> None:
    sessions = websocket.app.state.sessions
    settings = websocket.app.state.settings
    try:
        session = sessions.get(token)
    except UnknownSessionError as error:
        await websocket.close(code=CLOSE_UNKNOWN_SESSION, reason=str(error))
        return
    await websocket.accept()
    hud = asyncio.create_task(_send_hud(websocket, session))
    try:
        while True:
            text = await websocket.receive_text()
            session.touch()
            refusal = _handle(text, session, settings.max_message_bytes)
            if refusal is not None:
                await websocket.send_json({"type": "error", "detail": refusal})
    except WebSocketDisconnect:
        pass
    finally:
        hud.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await hud


def _handle(text: str, session: LiveSession, max_bytes: int) -> str | None:
    """Apply one message; the error to send back if it is not valid (nothing changes then)."""
    if len(text.encode()) > max_bytes:
        return f"message of {len(text.encode())} bytes refused: at most {max_bytes}"
    try:
        message = CLIENT_MESSAGE.validate_json(text)
    except ValidationError as error:
        return describe(error)
    if isinstance(message, InputMessage):
        session.latch.put(message.sample(), time.monotonic())
    else:
        session.reset(seed=message.seed)
    return None


async def _send_hud(websocket: WebSocket, session: LiveSession) -> None:
    while True:
        tick = session.latest
        await websocket.send_json(
            {
                "type": "hud",
                "t": round(tick.t, 3),
                "mode": tick.mode,
                "mode_switches": tick.mode_switches,
                "success": tick.task.success,
                "input_stale": session.latch.stale(time.monotonic()),
                "real_time_factor": round(session.real_time_factor(), 3),
            }
        )
        await asyncio.sleep(HUD_PERIOD_S)
