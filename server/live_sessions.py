"""The live sessions of a server, by token."""

from __future__ import annotations

import secrets
import threading
import time

from controllers import MODES
from server.live_session import LiveSession
from server.settings import Settings


class SessionError(Exception):
    """A live-session request that cannot be met; the message says why."""


class UnknownSessionError(SessionError, KeyError):
    def __str__(self) -> str:
        return "no live session with that token (it may have ended)"


class LiveSessions:
    """Creates, finds and closes live sessions; closes the ones left idle."""

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self._sessions: dict[str, LiveSession] = {}
        self._lock = threading.Lock()

    def create(
        self, scene: str, system: str, seed: int | None = None, modes: tuple[str, ...] = MODES
    ) -> LiveSession:
        """A new running session (scene and system names are checked by their registries)."""
        with self._lock:
            if len(self._sessions) >= self.settings.max_sessions:
                raise SessionError(f"the server runs at most {self.settings.max_sessions} live sessions")
            token = secrets.token_urlsafe(16)
            session = LiveSession(
                token, scene, system, self.settings, seed=seed, modes=modes, viewer=self.settings.viewer
            )
            self._sessions[token] = session
        session.start()
        return session

    def get(self, token: str) -> LiveSession:
        try:
            session = self._sessions[token]
        except KeyError:
            raise UnknownSessionError(token) from None
        session.touch()
        return session

    def close(self, token: str) -> None:
        with self._lock:
            session = self._sessions.pop(token, None)
        if session is None:
            raise UnknownSessionError(token)
        session.close()

    def close_idle(self, now_s: float | None = None) -> list[str]:
        """Close every session untouched for the idle timeout; their tokens."""
        now_s = time.monotonic() if now_s is None else now_s
        timeout = self.settings.session_idle_timeout_s
        with self._lock:
            idle = {t: s for t, s in self._sessions.items() if now_s - s.last_seen_s > timeout}
            for token in idle:
                del self._sessions[token]
        for session in idle.values():
            session.close()
        return list(idle)

    def close_all(self) -> None:
        for token in list(self._sessions):
            self.close(token)

    def __len__(self) -> int:
        return len(self._sessions)
