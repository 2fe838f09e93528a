"""Errors of live sessions; each message is a sentence a participant can be shown."""

from __future__ import annotations

SESSION_CLOSED = "This session was closed."
SESSION_CRASHED = "The simulation stopped unexpectedly."
SESSION_HUNG = "The simulation stopped responding."
SESSION_UNKNOWN = "There is no such session: the link may be wrong, or the session ended long ago."


def closed_idle(seconds: float) -> str:
    """Why a session nobody touched for ``seconds`` was closed."""
    return f"This session was closed after {seconds:.0f} s without input."


class SessionError(Exception):
    """A live-session request that cannot be met."""


class UnknownSessionError(SessionError, KeyError):
    def __str__(self) -> str:
        return SESSION_UNKNOWN


class SessionRefusedError(SessionError):
    """A scene, control system or mode list that the registries do not know (the
    message lists the valid ones)."""


class SessionEndedError(SessionError):
    """The session is over: closed (idle, or asked to), or its process crashed or hung."""
