"""The live sessions of a server, by token."""

from __future__ import annotations

import secrets
import threading
import time
from collections import Counter, OrderedDict
from dataclasses import dataclass
from typing import Any

from controllers import MODES
from server.client_address import address_key
from server.instances.names import routed
from server.live.errors import (
    SESSION_CLOSED,
    SessionEndedError,
    SessionError,
    SessionLimitError,
    UnknownSessionError,
    closed_at_lifetime,
    closed_idle,
    sandbox_full,
    too_many_from_address,
)
from server.live.session import LiveSession
from server.live.trial_log import TrialListener, TrialSpec
from server.settings import Settings

ENDED_KEPT = 4096
"""Ended sessions whose token is remembered, with why they ended (about 100 bytes
each): a page that comes back to one is told it has ended and why, not that it
never existed."""


@dataclass(frozen=True)
class _Ended:
    """Why a session ended, and whether it was a study trial's."""

    reason: str
    trial: bool


@dataclass(frozen=True)
class SandboxPlace:
    """A sandbox session's place: whose it is (the client's address key) and when it
    opened (time.monotonic() [s])."""

    address: str
    opened_s: float


class LiveSessions:
    """Creates, finds and closes live sessions; closes the ones left idle or ended.

    Of the ``max_sessions`` places, the sandbox may hold ``sandbox_max_sessions`` (the
    rest are a study's), each address ``sandbox_sessions_per_address`` of them, each
    for ``sandbox_session_lifetime_s`` at most."""

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self._sessions: dict[str, LiveSession] = {}
        self._ended: OrderedDict[str, _Ended] = OrderedDict()  # by token, oldest first
        self._starting = 0  # sessions whose process is starting, outside the lock
        self._sandbox: dict[str, SandboxPlace] = {}  # by token: running sandbox sessions
        self._sandbox_starting: Counter[str] = Counter()  # address -> sandbox sessions starting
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
        token: str | None = None,
    ) -> LiveSession:
        """A new running session (scene and system names are checked by their registries;
        the rest as LiveSession takes them: a study ``trial`` is recorded for ``listener``),
        with ``token`` (a study trial's is signed: server/instances/signing.py) or a random
        one. It counts against ``max_sessions`` only: the sandbox's are :meth:`open_sandbox`'s."""
        with self._lock:
            self._take_place()
        try:
            return self._start(
                scene,
                system,
                seed=seed,
                modes=modes,
                scene_options=scene_options,
                control=control,
                trial=trial,
                listener=listener,
                token=token,
            )
        finally:
            with self._lock:
                self._starting -= 1

    def open_sandbox(
        self,
        scene: str,
        system: str,
        client_host: str,
        seed: int | None = None,
        modes: tuple[str, ...] = MODES,
    ) -> LiveSession:
        """A new sandbox session for the client at ``client_host``: refused (SessionError)
        when the sandbox's places are taken, and (SessionLimitError) when that client's
        address holds its most already."""
        address = address_key(client_host)
        with self._lock:
            places = self.settings.sandbox_max_sessions
            if len(self._sandbox) + self._sandbox_starting.total() >= places:
                raise SessionError(sandbox_full(places))
            most = self.settings.sandbox_sessions_per_address
            held = sum(place.address == address for place in self._sandbox.values())
            if held + self._sandbox_starting[address] >= most:
                raise SessionLimitError(too_many_from_address(most))
            self._take_place()
            self._sandbox_starting[address] += 1
        try:
            session = self._start(scene, system, seed=seed, modes=modes)
            with self._lock:
                if session.token in self._sessions:  # not dropped meanwhile (it could have crashed)
                    self._sandbox[session.token] = SandboxPlace(address, time.monotonic())
            return session
        finally:
            with self._lock:
                self._starting -= 1
                self._sandbox_starting[address] -= 1
                if not self._sandbox_starting[address]:
                    del self._sandbox_starting[address]

    def _take_place(self) -> None:
        """Count a session that starts now against ``max_sessions`` (with the lock held)."""
        if len(self._sessions) + self._starting >= self.settings.max_sessions:
            raise SessionError(
                f"All {self.settings.max_sessions} live sessions this server runs are in use."
                " Please try again in a few minutes."
            )
        self._starting += 1

    def _start(self, scene: str, system: str, token: str | None = None, **options: Any) -> LiveSession:
        """A session whose token is ``token``, or this instance's name and a random secret
        (server/instances/names.py: the proxy sends what carries it here)."""
        token = token or routed(self.settings.instance, secrets.token_urlsafe(16))
        session = LiveSession(token, scene, system, self.settings, **options)
        with self._lock:
            self._sessions[token] = session
        return session

    def get(self, token: str, *, sandbox: bool = False) -> LiveSession:
        """The running session with that token. One that has ended (its process
        stopped or hangs) is dropped; it and every other that has ended are reported
        with why they ended (SessionEndedError). Finding a session is not using it: what
        drives it (input, a reset) calls its ``touch``. With ``sandbox``, a study trial's
        session, running or ended, is not known (the sandbox's API and pages would say
        it was one, show its system's name or restart it)."""
        session = self._sessions.get(token)
        if session is None:
            with self._lock:
                ended = self._ended.get(token)
            if ended is None or (sandbox and ended.trial):
                raise UnknownSessionError(token)
            raise SessionEndedError(ended.reason)
        if sandbox and session.trial is not None:
            raise UnknownSessionError(token)
        if session.ended:
            error = session.ended_error()
            self._drop(token, str(error))
            raise error
        return session

    def close(self, token: str, reason: str = SESSION_CLOSED) -> None:
        """Close a session when asked to, for ``reason`` (its page is told; by default
        "This session was closed.")."""
        if not self._drop(token, reason):
            raise UnknownSessionError(token)

    def _drop(self, token: str, reason: str) -> bool:
        with self._lock:
            session = self._sessions.pop(token, None)
            self._sandbox.pop(token, None)
            if session is not None:
                self._remember(token, session, reason)
        if session is not None:
            session.close(reason)
        return session is not None

    def _remember(self, token: str, session: LiveSession, reason: str) -> None:
        self._ended[token] = _Ended(reason, trial=session.trial is not None)
        while len(self._ended) > ENDED_KEPT:
            self._ended.popitem(last=False)

    def close_idle(self, now_s: float | None = None) -> list[str]:
        """Close every session that has ended, and every sandbox session idle for the idle
        timeout or open for its lifetime; their tokens. A study trial's session is its
        runner's to end (its time limit, its page away for the grace)."""
        now_s = time.monotonic() if now_s is None else now_s
        closing: dict[str, tuple[LiveSession, str]] = {}
        for token, session in list(self._sessions.items()):
            why = self._why_close(token, session, now_s)
            if why is not None:
                closing[token] = session, why
        with self._lock:
            closing = {t: c for t, c in closing.items() if self._sessions.pop(t, None) is not None}
            for token, (session, reason) in closing.items():
                self._sandbox.pop(token, None)
                self._remember(token, session, reason)
        for session, reason in closing.values():
            session.close(reason)
        return list(closing)

    def _why_close(self, token: str, session: LiveSession, now_s: float) -> str | None:
        if session.ended:
            return str(session.ended_error())
        if session.trial is not None:
            return None
        place = self._sandbox.get(token)
        lifetime = self.settings.sandbox_session_lifetime_s
        if place is not None and now_s - place.opened_s > lifetime:
            return closed_at_lifetime(lifetime)
        timeout = self.settings.session_idle_timeout_s
        if now_s - session.last_seen_s > timeout:
            return closed_idle(timeout)
        return None

    def running(self) -> list[LiveSession]:
        """The sessions running now (a snapshot: they may end as it is read)."""
        with self._lock:
            return [session for session in self._sessions.values() if not session.ended]

    def close_all(self) -> None:
        for token in list(self._sessions):
            self._drop(token, SESSION_CLOSED)

    def __len__(self) -> int:
        return len(self._sessions)
