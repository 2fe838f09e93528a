"""How many login passwords are checked at once, and how many logins may wait for a turn.

A check is one argon2id verification: 64 MiB and about 0.5 s of one core. Unbounded,
a flood of logins runs as many at once as the server has worker threads (FastAPI runs
the login route in a pool of 40): the live trials lose their cores and the server its
memory (issue 17: 200 failed logins at once took a live trial to a real-time factor of
0.35, and the server from 439 to 1263 MB). So checks take turns: at most ``at_once``
run, at most ``waiting`` more wait (each holds a worker thread while it waits, for
``wait_s`` at most), and any login beyond those is answered at once that the server is
busy (:class:`BusyError`), holding nothing.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager


class BusyError(Exception):
    """No turn for this login's check: the line was full, or the wait too long."""


class PasswordCheckLine:
    def __init__(self, *, at_once: int, waiting: int, wait_s: float) -> None:
        self._turns = threading.BoundedSemaphore(at_once)
        self._places = at_once + waiting
        self._taken = 0  # logins checking or waiting
        self._lock = threading.Lock()
        self.wait_s = wait_s

    @contextmanager
    def place(self) -> Iterator[Turn]:
        """A place in the line for the block (:class:`BusyError` when there is none); the
        block calls ``turn.wait()`` before it checks the password."""
        with self._lock:
            if self._taken >= self._places:
                raise BusyError()
            self._taken += 1
        turn = Turn(self._turns, self.wait_s)
        try:
            yield turn
        finally:
            turn.release()
            with self._lock:
                self._taken -= 1


class Turn:
    """A login's turn to check its password, once it has waited for it."""

    def __init__(self, turns: threading.BoundedSemaphore, wait_s: float) -> None:
        self._turns = turns
        self._wait_s = wait_s
        self._held = False

    def wait(self) -> None:
        """Until a check may run (:class:`BusyError` after ``wait_s``)."""
        if not self._turns.acquire(timeout=self._wait_s):
            raise BusyError()
        self._held = True

    def release(self) -> None:
        if self._held:
            self._held = False
            self._turns.release()
