"""The websocket a browser sends joystick input on, and receives the HUD state on."""

from __future__ import annotations

import asyncio
import contextlib
import time

from fastapi import APIRouter, WebSocket, WebSocketDisconnect
from pydantic import ValidationError

from server.errors import SessionEndedError, SessionError, UnknownSessionError
from server.live_session import LiveSession
from server.messages import CLIENT_MESSAGE, InputMessage, ResetMessage, describe

router = APIRouter()

HUD_PERIOD_S = 0.1
"""The HUD state goes to the browser ten times a second."""
HUD_FIELDS = ("t", "mode", "mode_switches", "success", "input_stale", "real_time_factor")
CLOSE_UNKNOWN_SESSION = 4404
CLOSE_SESSION_ENDED = 4410


@router.websocket("/ws/sessions/{token}/input")
async def input_socket(websocket: WebSocket, token: str) -> None:
    sessions = websocket.app.state.sessions
    settings = websocket.app.state.settings
    try:
        session = sessions.get(token)
    except UnknownSessionError as error:
        await websocket.close(code=CLOSE_UNKNOWN_SESSION, reason=str(error))
        return
    except SessionEndedError as error:
        await websocket.close(code=CLOSE_SESSION_ENDED, reason=str(error))
        return
    await websocket.accept()
    hud = asyncio.create_task(_send_hud(websocket, session))
    try:
        while True:
            text = await websocket.receive_text()
            arrival_s = time.monotonic()
            session.touch()
            message = _parse(text, settings.max_message_bytes)
            if isinstance(message, str):
                await websocket.send_json({"type": "error", "detail": message})
            elif isinstance(message, InputMessage):
                session.put_input(message.sample(), arrival_s)
            else:  # a reset waits for the session's reply: not on the event loop
                await asyncio.to_thread(session.reset, seed=message.seed)
    except WebSocketDisconnect:
        pass
    except SessionError as error:  # the session's process ended under us
        await websocket.close(code=CLOSE_SESSION_ENDED, reason=str(error))
    finally:
        hud.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await hud


def _parse(text: str, max_bytes: int) -> InputMessage | ResetMessage | str:
    """The message, or the error to send back if it is not valid (nothing changes then)."""
    if len(text.encode()) > max_bytes:
        return f"message of {len(text.encode())} bytes refused: at most {max_bytes}"
    try:
        return CLIENT_MESSAGE.validate_json(text)
    except ValidationError as error:
        return describe(error)


async def _send_hud(websocket: WebSocket, session: LiveSession) -> None:
    while True:
        if session.ended:  # its process stopped or hangs: say so, even to a page sending nothing
            await websocket.close(code=CLOSE_SESSION_ENDED, reason=str(session.ended_error()))
            return
        state = session.state()
        hud = {key: state[key] for key in HUD_FIELDS}
        await websocket.send_json({"type": "hud", **hud, "t": round(hud["t"], 3)})
        await asyncio.sleep(HUD_PERIOD_S)
