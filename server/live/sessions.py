"""The live sessions of a server, by token."""

from __future__ import annotations

import secrets
import threading
import time
from collections import OrderedDict
from typing import Any

from controllers import MODES
from server.live.errors import (
    SESSION_CLOSED,
    SessionEndedError,
    SessionError,
    UnknownSessionError,
    closed_idle,
)
from server.live.session import LiveSession, TrialListener, TrialSpec
from server.settings import Settings

ENDED_KEPT = 4096
"""Ended sessions whose token is remembered, with why they ended (about 100 bytes
each): a page that comes back to one is told it has ended and why, not that it
never existed."""


class LiveSessions:
    """Creates, finds and closes live sessions; closes the ones left idle or ended."""

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self._sessions: dict[str, LiveSession] = {}
        self._ended: OrderedDict[str, str] = OrderedDict()  # token -> why it ended, oldest first
        self._starting = 0  # sessions whose process is starting, outside the lock
        self._lock = threading.Lock()

    def create(
        self,
        scene: str,
        system: str,
        seed: int | None = None,
        modes: tuple[str, ...] = MODES,
        *,
        scene_options: dict[str, Any] | None = None,
        control: dict[str, float] | None = None,
        trial: TrialSpec | None = None,
        listener: TrialListener | None = None,
    ) -> LiveSession:
        """A new running session (scene and system names are checked by their registries;
        the rest as LiveSession takes them: a study ``trial`` is recorded for ``listener``)."""
        with self._lock:
            if len(self._sessions) + self._starting >= self.settings.max_sessions:
                raise SessionError(
                    f"All {self.settings.max_sessions} live sessions this server runs are in use."
                    " Please try again in a few minutes."
                )
            self._starting += 1
        try:
            token = secrets.token_urlsafe(16)
            session = LiveSession(
                token,
                scene,
                system,
                self.settings,
                seed=seed,
                modes=modes,
                scene_options=scene_options,
                control=control,
                trial=trial,
                listener=listener,
            )
            with self._lock:
                self._sessions[token] = session
        finally:
            with self._lock:
                self._starting -= 1
        return session

    def get(self, token: str) -> LiveSession:
        """The running session with that token. One that has ended (its process
        stopped or hangs) is dropped; it and every other that has ended are reported
        with why they ended (SessionEndedError)."""
        session = self._sessions.get(token)
        if session is None:
            with self._lock:
                reason = self._ended.get(token)
            if reason is None:
                raise UnknownSessionError(token)
            raise SessionEndedError(reason)
        if session.ended:
            error = session.ended_error()
            self._drop(token, str(error))
            raise error
        session.touch()
        return session

    def close(self, token: str, reason: str = SESSION_CLOSED) -> None:
        """Close a session when asked to, for ``reason`` (its page is told; by default
        "This session was closed.")."""
        if not self._drop(token, reason):
            raise UnknownSessionError(token)

    def _drop(self, token: str, reason: str) -> bool:
        with self._lock:
            session = self._sessions.pop(token, None)
            if session is not None:
                self._remember(token, reason)
        if session is not None:
            session.close(reason)
        return session is not None

    def _remember(self, token: str, reason: str) -> None:
        self._ended[token] = reason
        while len(self._ended) > ENDED_KEPT:
            self._ended.popitem(last=False)

    def close_idle(self, now_s: float | None = None) -> list[str]:
        """Close every session untouched for the idle timeout, or ended; their tokens."""
        now_s = time.monotonic() if now_s is None else now_s
        timeout = self.settings.session_idle_timeout_s
        closing: dict[str, tuple[LiveSession, str]] = {}
        for token, session in list(self._sessions.items()):
            if session.ended:
                closing[token] = session, str(session.ended_error())
            elif now_s - session.last_seen_s > timeout:
                closing[token] = session, closed_idle(timeout)
        with self._lock:
            closing = {t: c for t, c in closing.items() if self._sessions.pop(t, None) is not None}
            for token, (_, reason) in closing.items():
                self._remember(token, reason)
        for session, reason in closing.values():
            session.close(reason)
        return list(closing)

    def close_all(self) -> None:
        for token in list(self._sessions):
            self._drop(token, SESSION_CLOSED)

    def __len__(self) -> int:
        return len(self._sessions)
