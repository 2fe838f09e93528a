"""Errors of live sessions; each message says why, in words a web page can show."""

from __future__ import annotations


class SessionError(Exception):
    """A live-session request that cannot be met."""


class UnknownSessionError(SessionError, KeyError):
    def __str__(self) -> str:
        return "no live session with that token (it may have ended)"


class SessionRefusedError(SessionError):
    """A scene, control system or mode list that the registries do not know (the
    message lists the valid ones)."""


class SessionEndedError(SessionError):
    """The session's process is gone (it stopped, or it crashed)."""
