"""FastAPI dependencies: the live sessions and the session a request names."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, HTTPException, Request, status

from server.live_session import LiveSession
from server.live_sessions import LiveSessions, UnknownSessionError


def get_sessions(request: Request) -> LiveSessions:
    sessions: LiveSessions = request.app.state.sessions
    return sessions


SessionsDep = Annotated[LiveSessions, Depends(get_sessions)]


def get_session(token: str, sessions: SessionsDep) -> LiveSession:
    try:
        return sessions.get(token)
    except UnknownSessionError as error:
        raise HTTPException(status.HTTP_404_NOT_FOUND, str(error)) from None


SessionDep = Annotated[LiveSession, Depends(get_session)]
