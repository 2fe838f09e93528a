"""The live sessions of a server, by token."""

from __future__ import annotations

import secrets
import threading
import time

from controllers import MODES
from server.errors import SessionError, UnknownSessionError
from server.live_session import LiveSession
from server.settings import Settings


class LiveSessions:
    """Creates, finds and closes live sessions; closes the ones left idle or ended."""

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self._sessions: dict[str, LiveSession] = {}
        self._starting = 0  # sessions whose process is starting, outside the lock
        self._lock = threading.Lock()

    def create(
        self, scene: str, system: str, seed: int | None = None, modes: tuple[str, ...] = MODES
    ) -> LiveSession:
        """A new running session (scene and system names are checked by their registries)."""
        with self._lock:
            if len(self._sessions) + self._starting >= self.settings.max_sessions:
                raise SessionError(f"the server runs at most {self.settings.max_sessions} live sessions")
            self._starting += 1
        try:
            token = secrets.token_urlsafe(16)
            session = LiveSession(token, scene, system, self.settings, seed=seed, modes=modes)
            with self._lock:
                self._sessions[token] = session
        finally:
            with self._lock:
                self._starting -= 1
        return session

    def get(self, token: str) -> LiveSession:
        """The running session with that token; one that has ended (its process
        stopped or hangs) is dropped and reported (SessionEndedError)."""
        try:
            session = self._sessions[token]
        except KeyError:
            raise UnknownSessionError(token) from None
        if session.ended:
            error = session.ended_error()
            self._drop(token)
            raise error
        session.touch()
        return session

    def close(self, token: str) -> None:
        if not self._drop(token):
            raise UnknownSessionError(token)

    def _drop(self, token: str) -> bool:
        with self._lock:
            session = self._sessions.pop(token, None)
        if session is not None:
            session.close()
        return session is not None

    def close_idle(self, now_s: float | None = None) -> list[str]:
        """Close every session untouched for the idle timeout, or ended; their tokens."""
        now_s = time.monotonic() if now_s is None else now_s
        timeout = self.settings.session_idle_timeout_s
        with self._lock:
            idle = {t: s for t, s in self._sessions.items() if now_s - s.last_seen_s > timeout or s.ended}
            for token in idle:
                del self._sessions[token]
        for session in idle.values():
            session.close()
        return list(idle)

    def close_all(self) -> None:
        for token in list(self._sessions):
            self._drop(token)

    def __len__(self) -> int:
        return len(self._sessions)
