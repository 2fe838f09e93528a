"""Errors of live sessions; each message is a sentence a participant can be shown."""

from __future__ import annotations

SESSION_CLOSED = "This session was closed."
SESSION_CRASHED = "The simulation stopped unexpectedly."
SESSION_HUNG = "The simulation stopped responding."
SESSION_UNKNOWN = "There is no such session: the link may be wrong, or the session ended long ago."


def closed_idle(seconds: float) -> str:
    """Why a session nobody touched for ``seconds`` was closed."""
    return f"This session was closed after {seconds:.0f} s without input."


def closed_at_lifetime(seconds: float) -> str:
    """Why a sandbox session was closed ``seconds`` after it opened."""
    lasts = f"{seconds / 60:g} min" if seconds >= 60 else f"{seconds:g} s"
    return (
        f"This session was closed: a sandbox session lasts at most {lasts}. Start a new one to drive again."
    )


def sandbox_full(places: int) -> str:
    return (
        f"All {places} places for trying the robot out are in use (the others are kept for a"
        " study's participants). Please try again in a few minutes."
    )


def too_many_from_address(most: int) -> str:
    return (
        f"Your address already has {most} sandbox sessions open, the most it may have at once:"
        " close one (or let it end) to start another."
    )


class SessionError(Exception):
    """A live-session request that cannot be met."""


class UnknownSessionError(SessionError, KeyError):
    def __str__(self) -> str:
        return SESSION_UNKNOWN


class SessionRefusedError(SessionError):
    """A scene, control system or mode list that the registries do not know (the
    message lists the valid ones)."""


class SessionLimitError(SessionError):
    """A sandbox session refused because the client's address holds as many as it may."""


class SessionEndedError(SessionError):
    """The session is over: closed (idle, or asked to), or its process crashed or hung."""
