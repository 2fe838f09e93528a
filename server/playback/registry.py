"""The playbacks of a server, by token: capped, reused, closed when nobody watches them."""

from __future__ import annotations

import secrets
import threading
import time

from server.instances.names import routed
from server.playback.process import Playback, PlaybackError
from server.playback.resimulation import StoredBatch
from server.replay import ReplaySpec


class PlaybacksFullError(PlaybackError):
    """Every playback a server runs is in use."""


class Playbacks:
    """Creates, finds and closes the playbacks of a server. Thread-safe."""

    def __init__(
        self, *, idle_timeout_s: float, viewer: bool, display_hz: float, most: int, instance: str
    ) -> None:
        """``most``: playbacks at once (Settings.max_playbacks); one untouched for
        ``idle_timeout_s`` [s] is closed by :meth:`close_idle`. Their tokens carry the
        ``instance``'s name (server/instances/names.py)."""
        self.idle_timeout_s, self.most, self.instance = idle_timeout_s, most, instance
        self._viewer, self._display_hz = viewer, display_hz
        self._playbacks: dict[str, Playback] = {}
        self._owners: dict[tuple[int, int], str] = {}  # (experimenter, trial) -> token
        self._starting = 0
        self._lock = threading.Lock()

    def open(
        self, experimenter_id: int, trial_id: int, spec: ReplaySpec, batches: list[StoredBatch]
    ) -> Playback:
        """The experimenter's playback of the trial: the one they have open, else a new
        one (blocks while it starts: a fraction of a second). PlaybacksFullError when
        the server runs as many as it may; PlaybackError if the trial cannot be replayed."""
        key = (experimenter_id, trial_id)
        with self._lock:
            token = self._owners.get(key)
            existing = self._playbacks.get(token) if token is not None else None
            if existing is not None and not existing.ended:
                existing.touch()
                return existing
            gone = self._drop(token) if existing is not None else None
        if gone is not None:  # its process has ended: free what the handle holds
            gone.close()
        with self._lock:
            if len(self._playbacks) + self._starting >= self.most:
                raise PlaybacksFullError(
                    f"All {self.most} replays this server runs at once are in use;"
                    " close one or try again in a minute."
                )
            self._starting += 1
        try:
            token = routed(self.instance, secrets.token_urlsafe(16))
            playback = Playback(
                token, trial_id, spec, batches, viewer=self._viewer, display_hz=self._display_hz
            )
            with self._lock:
                self._playbacks[token] = playback
                self._owners[key] = token
        finally:
            with self._lock:
                self._starting -= 1
        return playback

    def get(self, token: str) -> Playback:
        """The running playback with that token (PlaybackError: none, or it has ended)."""
        playback = self._playbacks.get(token)
        if playback is None or playback.ended:
            raise PlaybackError("This replay is not running (closed, or idle for too long): start it again.")
        playback.touch()
        return playback

    def close(self, token: str) -> None:
        with self._lock:
            playback = self._drop(token)
        if playback is None:
            raise PlaybackError("This replay is not running.")
        playback.close()

    def close_idle(self, now_s: float | None = None) -> list[str]:
        """Close every playback untouched for the idle timeout, or ended; their tokens."""
        now_s = time.monotonic() if now_s is None else now_s
        with self._lock:
            tokens = [
                token
                for token, playback in self._playbacks.items()
                if playback.ended or now_s - playback.last_seen_s > self.idle_timeout_s
            ]
            closing = [playback for token in tokens if (playback := self._drop(token)) is not None]
        for playback in closing:
            playback.close("This replay was closed after a while with nobody watching.")
        return tokens

    def close_all(self) -> None:
        with self._lock:
            closing = [playback for token in list(self._playbacks) if (playback := self._drop(token))]
        for playback in closing:
            playback.close("The server stopped.")

    def _drop(self, token: str | None) -> Playback | None:
        """Forget a playback (call with the lock held); the caller closes it."""
        playback = self._playbacks.pop(token, None) if token is not None else None
        if playback is not None:
            self._owners = {key: t for key, t in self._owners.items() if t != token}
        return playback

    def __len__(self) -> int:
        return len(self._playbacks)
