"""The websocket a browser sends joystick input on, and receives the HUD state on.

One page drives a session at a time: the first input, reset, client or view_shown
message on a socket makes it the session's driver, and the socket that drove before is
closed (CLOSE_REPLACED). A socket that only listens to the HUD drives nothing.
Every socket is accepted first, so that a page always learns, from the close
code and its reason, why it cannot go on: the page reconnects on none of
CLOSE_UNKNOWN_SESSION, CLOSE_SESSION_ENDED, CLOSE_REPLACED and CLOSE_TRIAL_OVER.

A study trial's session is blind: its HUD names the system by the participant's
label (System A), never by its name, and the page cannot restart the trial.
When the trial's end is stored the runner closes the session, and its sockets
close with CLOSE_TRIAL_OVER: the page goes on to its next step.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections import Counter
from dataclasses import dataclass

from fastapi import APIRouter, WebSocket, WebSocketDisconnect
from pydantic import ValidationError

from controllers import system_modes
from server.live.errors import SessionEndedError, SessionError, UnknownSessionError
from server.live.session import LiveSession
from server.trials.runner import TrialRunner
from server.webapp.messages import (
    PAGE_MESSAGE,
    AnyPageMessage,
    ClientMessage,
    InputMessage,
    ResetMessage,
    ShownMessage,
    describe,
)

router = APIRouter()

HUD_PERIOD_S = 0.1
"""The HUD state goes to the browser ten times a second."""
HUD_FIELDS = (
    *("t", "system", "mode", "mode_switches", "success", "input_stale", "real_time_factor"),
    *("gripper", "gripper_command", "progress", "trial", "instruction"),
    *("started", "trial_over", "outcome", "time_limit_s", "waits_for_neutral", "held_back_by"),
)
"""What the HUD message carries of the session's state; ``waits_for_neutral``: after a
mode switch the new mode ignores the stick until it is let go (the page says so);
``held_back_by``: what the arm presses on while it cannot move as asked, in words."""
CLOSE_UNSUPPORTED = 1003
CLOSE_UNKNOWN_SESSION = 4404
CLOSE_REPLACED = 4409
CLOSE_SESSION_ENDED = 4410
CLOSE_TRIAL_OVER = 4000
"""A study trial's end is stored: the page goes on (the reason says how it ended)."""
REPLACED = "This session is now driven from another page."
TEXT_ONLY = "This socket takes JSON text messages only."
NO_RESTART = "A study trial runs once: it cannot be restarted from the page."


@dataclass(frozen=True)
class Closing:
    """How the server ends a socket: a close code and a sentence for the participant."""

    code: int
    reason: str


FINISHED = ("success", "timeout", "abandoned")
"""Trial outcomes after which the page goes on (an interrupted trial runs again)."""


def closing_for(error: SessionError, trial_outcome: str | None = None) -> Closing:
    """How a socket to a session that is gone ends; ``trial_outcome``: how the study
    trial the session ran ended, once that is stored."""
    if isinstance(error, UnknownSessionError):
        return Closing(CLOSE_UNKNOWN_SESSION, str(error))
    if trial_outcome in FINISHED:
        return Closing(CLOSE_TRIAL_OVER, str(error))
    return Closing(CLOSE_SESSION_ENDED, str(error))


class Drivers:
    """The socket that drives each session (by token), and how many sockets each session
    has open, on the event loop's thread."""

    def __init__(self) -> None:
        self._drivers: dict[str, asyncio.Event] = {}
        self._open: Counter[str] = Counter()

    def opened(self, token: str) -> None:
        """A page's socket to the session is open (it may not have sent anything yet)."""
        self._open[token] += 1

    def closed(self, token: str) -> None:
        self._open[token] -= 1
        if self._open[token] <= 0:
            del self._open[token]

    def take_over(self, token: str, replaced: asyncio.Event) -> None:
        """The socket whose ``replaced`` event this is drives the session now; the one
        before it is told (its event is set)."""
        previous = self._drivers.get(token)
        if previous is not replaced:
            if previous is not None:
                previous.set()
            self._drivers[token] = replaced

    def leave(self, token: str, replaced: asyncio.Event) -> None:
        if self._drivers.get(token) is replaced:
            del self._drivers[token]

    def driving(self, token: str) -> bool:
        """Whether a socket drives the session now."""
        return token in self._drivers

    def present(self, token: str) -> bool:
        """Whether a page is there for the session: a socket of it is open, whether or not
        it has sent anything. A study trial's page connects before its 3D view loads,
        which can take a minute, and sends nothing while the view starves its script;
        it is there all the while (:meth:`server.trials.runner.TrialRunner.watch`)."""
        return token in self._open


@router.websocket("/ws/sessions/{token}/input")
async def input_socket(websocket: WebSocket, token: str) -> None:
    await websocket.accept()
    trials: TrialRunner = websocket.app.state.trials
    try:
        session = websocket.app.state.sessions.get(token)
    except SessionError as error:
        await close_with(websocket, closing_for(error, trials.stored_outcome(token)))
        return
    drivers: Drivers = websocket.app.state.drivers
    drivers.opened(token)
    replaced = asyncio.Event()
    jobs = [
        asyncio.create_task(_receive(websocket, session, drivers, replaced)),
        asyncio.create_task(_send_hud(websocket, session, trials)),
        asyncio.create_task(_until_replaced(replaced)),
    ]
    try:
        done, _ = await asyncio.wait(jobs, return_when=asyncio.FIRST_COMPLETED)
        closing = next(iter(done)).result()
    except WebSocketDisconnect:  # the page went while a message was being sent to it
        closing = None
    finally:
        drivers.leave(token, replaced)
        drivers.closed(token)
        for job in jobs:
            job.cancel()
        for job in jobs:
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await job
    if closing is not None:
        await close_with(websocket, closing)


async def close_with(websocket: WebSocket, closing: Closing) -> None:
    # The page has gone meanwhile: Starlette says so with RuntimeError, uvicorn with
    # ClientDisconnected (an OSError), which newer Starlette turns into WebSocketDisconnect.
    with contextlib.suppress(RuntimeError, OSError, WebSocketDisconnect):
        await websocket.close(code=closing.code, reason=closing.reason)


async def _until_replaced(replaced: asyncio.Event) -> Closing:
    await replaced.wait()
    return Closing(CLOSE_REPLACED, REPLACED)


async def _receive(
    websocket: WebSocket, session: LiveSession, drivers: Drivers, replaced: asyncio.Event
) -> Closing | None:
    """Take the page's messages until it goes (None) or must be closed."""
    max_bytes = websocket.app.state.settings.max_message_bytes
    while True:
        received = await websocket.receive()
        arrival_s = time.monotonic()
        if received["type"] == "websocket.disconnect":
            return None
        text = received.get("text")
        if text is None:  # a binary frame
            return Closing(CLOSE_UNSUPPORTED, TEXT_ONLY)
        message = _parse(text, max_bytes)
        if isinstance(message, str):
            await websocket.send_json({"type": "error", "detail": message})
            continue
        if replaced.is_set():  # replaced since: take nothing more (the socket is closing)
            return Closing(CLOSE_REPLACED, REPLACED)
        if isinstance(message, ResetMessage) and session.trial is not None:
            await websocket.send_json({"type": "error", "detail": NO_RESTART})
            continue
        drivers.take_over(session.token, replaced)
        if not isinstance(message, ClientMessage):  # input, the view and resets: the idle clock starts again
            session.touch()
        try:
            if isinstance(message, InputMessage):
                session.put_input(message.sample(), arrival_s)
            elif isinstance(message, ClientMessage):
                session.report_client(message.report(), arrival_s)
            elif isinstance(message, ShownMessage):  # a study trial's clock starts (once)
                session.view_shown(arrival_s)
            else:  # a reset waits for the session's reply: not on the event loop
                await asyncio.to_thread(session.reset, seed=message.seed)
        except SessionEndedError as error:  # its process ended, or its trial ended
            return closing_for(error, websocket.app.state.trials.stored_outcome(session.token))


def _parse(text: str, max_bytes: int) -> AnyPageMessage | str:
    """The message, or the error to send back if it is not valid (nothing changes then)."""
    size = len(text.encode())
    if size > max_bytes:
        return f"message of {size} bytes refused: at most {max_bytes} bytes"
    try:
        return PAGE_MESSAGE.validate_json(text)
    except ValidationError as error:
        return describe(error)


async def _send_hud(websocket: WebSocket, session: LiveSession, trials: TrialRunner) -> Closing:
    while True:
        if session.ended:  # closed, or its process stopped or hangs: say so, even to a silent page
            # Its last state first: a trial's says how it ended and when (its end may be
            # stored between two sends), which the page's HUD shows.
            await websocket.send_json(hud_of(session, trials))
            return closing_for(session.ended_error(), trials.stored_outcome(session.token))
        await websocket.send_json(hud_of(session, trials))
        await asyncio.sleep(HUD_PERIOD_S)


def hud_of(session: LiveSession, trials: TrialRunner) -> dict[str, object]:
    """The HUD message of the session's latest state. A study trial's names its system
    by the participant's label only (None if the runner no longer knows it), and says
    no mode for a system without mode switching: SCL's one mode is its name."""
    state = session.state()
    hud = {key: state[key] for key in HUD_FIELDS}
    if session.trial is not None:
        hud["system"] = trials.label_for(session.token)
        if len(system_modes(session.system_name)) == 1:
            hud["mode"] = None
    return {"type": "hud", **hud, "t": round(state["t"], 3)}
