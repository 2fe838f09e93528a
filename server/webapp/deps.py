"""FastAPI dependencies: the study database, the live sessions and the session a
request names, and the trial runner."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Annotated

from fastapi import Depends, HTTPException, Request, status
from sqlmodel import Session

from controllers import MODES, SYSTEM_NAMES
from scenes import SCENE_NAMES
from server.live.errors import (
    SessionEndedError,
    SessionError,
    SessionLimitError,
    SessionRefusedError,
    UnknownSessionError,
)
from server.live.session import LiveSession
from server.live.sessions import LiveSessions
from server.trials.runner import TrialRunner


def get_database(request: Request) -> Iterator[Session]:
    """A database session for the request, closed after it (the study's functions
    commit their own writes)."""
    with Session(request.app.state.engine) as session:
        yield session


DatabaseDep = Annotated[Session, Depends(get_database)]


def get_trials(request: Request) -> TrialRunner:
    trials: TrialRunner = request.app.state.trials
    return trials


TrialsDep = Annotated[TrialRunner, Depends(get_trials)]


def get_sessions(request: Request) -> LiveSessions:
    sessions: LiveSessions = request.app.state.sessions
    return sessions


SessionsDep = Annotated[LiveSessions, Depends(get_sessions)]


def get_session(token: str, sessions: SessionsDep) -> LiveSession:
    return _found(sessions, token, sandbox=False)


SessionDep = Annotated[LiveSession, Depends(get_session)]


def get_sandbox_session(token: str, sessions: SessionsDep) -> LiveSession:
    """A session outside any study: a study trial's session, running or ended, is not
    there for the sandbox's API and pages (404), which would show its system's name or
    restart it, or say that the token was a session's."""
    return _found(sessions, token, sandbox=True)


def _found(sessions: LiveSessions, token: str, *, sandbox: bool) -> LiveSession:
    try:
        return sessions.get(token, sandbox=sandbox)
    except UnknownSessionError as error:
        raise HTTPException(status.HTTP_404_NOT_FOUND, str(error)) from None
    except SessionEndedError as error:
        raise HTTPException(status.HTTP_410_GONE, str(error)) from None


SandboxSessionDep = Annotated[LiveSession, Depends(get_sandbox_session)]


def open_session(
    request: Request, scene: str, system: str, seed: int | None, modes: tuple[str, ...] = MODES
) -> LiveSession:
    """A new sandbox session for the request's client, or the HTTP error a request for
    it deserves: 422 for a name that does not exist (the message lists the valid ones),
    429 when the client's address holds its most, 503 when the sandbox is full."""
    unknown = _unknown_name(scene, system)
    if unknown is not None:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, unknown)
    sessions: LiveSessions = request.app.state.sessions
    client_host = request.client.host if request.client is not None else ""
    try:
        return sessions.open_sandbox(scene, system, client_host, seed=seed, modes=modes)
    except SessionRefusedError as error:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, str(error)) from None
    except SessionLimitError as error:
        raise HTTPException(status.HTTP_429_TOO_MANY_REQUESTS, str(error)) from None
    except SessionError as error:
        raise HTTPException(status.HTTP_503_SERVICE_UNAVAILABLE, str(error)) from None


def _unknown_name(scene: str, system: str) -> str | None:
    """Why a scene or system name is not one there is, in words that do not repeat it
    (the registries' own errors quote the name, for the command line)."""
    if scene not in SCENE_NAMES:
        return f"scene: not a scene there is; valid scenes: {', '.join(SCENE_NAMES)}"
    if system not in SYSTEM_NAMES:
        return f"system: not a control system there is; valid systems: {', '.join(SYSTEM_NAMES)}"
    return None


SANDBOX_OFF = "The sandbox is off on this server: sessions here are started by a study."


def sandbox_on(request: Request) -> None:
    """Sessions outside a study exist only while the settings allow the sandbox: a
    page asked for is not there (404), a session asked for is refused (403); the
    app's error handlers answer JSON under /api and a page elsewhere."""
    if not request.app.state.settings.sandbox:
        missing = request.method == "GET"
        code = status.HTTP_404_NOT_FOUND if missing else status.HTTP_403_FORBIDDEN
        raise HTTPException(code, SANDBOX_OFF)
