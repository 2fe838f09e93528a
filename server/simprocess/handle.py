"""The web server's handle on a simulation process: start it, send to it, ask it, close it.

The handle starts the process from the fork server with its end of a pipe, waits for
it to say it is Ready (or why not), and then reads what it sends on a thread of its
own. A process is over when it is closed (with a reason), when it has ended by itself
(it crashed), or, for a kind that says how long its silence may last, when it has
sent nothing for that long (it hangs, and is killed when closed). What each kind
raises, and says, then is its ``Failures``.
"""

from __future__ import annotations

import contextlib
import logging
import queue
import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

from server.simprocess import child
from server.simprocess.fork_server import PROCESSES, no_main_module
from server.simprocess.messages import Close, Failed, Ready, Refused, Reply, Request, State

START_TIMEOUT_S = 60.0
"""Longest wait for a process to start (the first one starts the fork server, which
imports MuJoCo, pinocchio and viser; later ones take a fraction of a second)."""
REPLY_TIMEOUT_S = 5.0
"""Longest wait for the reply to a request."""
CLOSE_TIMEOUT_S = 2.0
"""How long a closed process has to end by itself before it is killed."""

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Failures:
    """What a kind of simulation process raises when it fails, and the sentences, for
    people, in the errors."""

    error: type[Exception]
    """Raised when the process could not start."""
    refused: type[Exception]
    """Raised when the process refused what it was given to start (Refused)."""
    ended: type[Exception]
    """Raised once the process has ended: closed, crashed or hung."""
    not_started: str
    """The process did not start in time (formatted with ``timeout_s``)."""
    sent_before_start: str
    """The process sent something other than Ready first (formatted with ``reply``)."""
    hung: str
    """The process is running but says nothing."""
    crashed: str
    """The process ended by itself."""


class SimProcess(ABC):
    """The web server's handle on one simulation process. Thread-safe: sending is
    serialised, one request is asked at a time, and what the process sends is read on
    the handle's reader thread and given to ``_receive``. A kind subclasses it with its
    ``FAILURES``, its ``_receive`` and its own requests."""

    FAILURES: ClassVar[Failures]

    def __init__(
        self,
        serve: Callable[..., None],
        args: tuple[Any, ...],
        *,
        name: str,
        label: str,
        nice: int = 0,
        silence_timeout_s: float | None = None,
    ) -> None:
        """Start ``serve(connection, *args)`` in a process of its own named ``name`` (its
        CPU priority ``nice`` lower) and wait until it is Ready; raises the kind's
        errors if it cannot start. ``label`` names it in the logs. With a
        ``silence_timeout_s`` [s], a process that has sent nothing for that long is
        not responding. Call it last in a subclass's ``__init__``: the reader starts
        here, and ``_receive`` may run at once."""
        self.label = label
        self.last_seen_s = time.monotonic()
        self._silence_timeout_s = silence_timeout_s
        self._end_reason: str | None = None
        self._connection, theirs = PROCESSES.Pipe()
        self._process = PROCESSES.Process(
            target=child.main, args=(serve, nice, theirs, *args), name=name, daemon=True
        )
        with no_main_module():
            self._process.start()
        theirs.close()
        try:
            ready = self._await_start()
        except BaseException:
            self._stop_process()
            raise
        self.viewer_port = ready.viewer_port
        """The process's viser server on loopback (None: no view)."""
        self._state = ready.state
        self._heard_at_s = time.monotonic()
        self._send_lock = threading.RLock()
        self._ask_lock = threading.Lock()
        self._asked = 0
        self._replies: queue.SimpleQueue[Reply | None] = queue.SimpleQueue()
        self._reader = threading.Thread(target=self._read, name=f"reader-{name}", daemon=True)
        self._reader.start()

    @property
    def running(self) -> bool:
        return self._process.is_alive()

    @property
    def responding(self) -> bool:
        """Whether the process has sent anything within its silence timeout (always, for
        a kind without one); a hung process is running but not responding."""
        timeout = self._silence_timeout_s
        return timeout is None or time.monotonic() - self._heard_at_s < timeout

    @property
    def ended(self) -> bool:
        """It was closed, or its process has ended or hangs: either way, it is over."""
        return self._end_reason is not None or not (self.running and self.responding)

    @property
    def pid(self) -> int | None:
        """The process id (for the operator: a session is one process)."""
        return self._process.pid

    @property
    def exit_code(self) -> int | None:
        """The process's exit code once it has ended (negative: killed by that signal)."""
        return self._process.exitcode

    def touch(self) -> None:
        """Someone uses it (input, a reset, a control, a view came in): its idle clock
        starts again."""
        self.last_seen_s = time.monotonic()

    def state(self) -> State:
        """The latest state the process sent (at most child.STATE_PERIOD_S old while it runs)."""
        return self._state

    def send(self, message: object) -> None:
        """Send a message; raises the kind's ended error if the pipe is gone. It never
        blocks for long as long as the kind keeps few messages in the pipe (the send
        lock may be held around it, to send in order with other state)."""
        with self._send_lock:
            try:
                self._connection.send(message)
            except (OSError, ValueError):  # a broken pipe, or our end already closed
                raise self.ended_error() from None

    def ask(self, request: Callable[[int], Request]) -> Reply:
        """Send the request made with its number and wait for its reply (at most
        REPLY_TIMEOUT_S: after that the process hangs). One request at a time."""
        with self._ask_lock:
            self._asked += 1
            number = self._asked
            self.send(request(number))
            deadline = time.monotonic() + REPLY_TIMEOUT_S
            while True:
                try:
                    reply = self._replies.get(timeout=max(0.0, deadline - time.monotonic()))
                except queue.Empty:
                    raise self.FAILURES.ended(self.FAILURES.hung) from None
                if reply is None:
                    raise self.ended_error()
                if reply.number == number:  # not the late answer to an earlier one
                    return reply

    def close(self, reason: str) -> None:
        """Stop the process, for ``reason`` (a sentence for people, given to every later
        request): it has CLOSE_TIMEOUT_S to end by itself, unless it has stopped
        responding; then it is killed."""
        with self._send_lock:
            if self._end_reason is None:
                self._end_reason = reason
            with contextlib.suppress(self.FAILURES.ended):
                self.send(Close())
        self._stop_process(CLOSE_TIMEOUT_S if self.responding else 0.0)
        # The process has ended, so the reader sees the end of the pipe and stops; our
        # end is closed after it (closed under its recv, the connection fails oddly).
        if threading.current_thread() is not self._reader:
            self._reader.join(CLOSE_TIMEOUT_S)
        self._connection.close()

    def ended_reason(self) -> str:
        """How it ended, in words for people: the reason it was closed for, else hung or
        crashed."""
        if self._end_reason is not None:
            return self._end_reason
        self._process.join(0.1)
        if self._process.is_alive():
            return self.FAILURES.hung
        log.warning("%s: its process ended, exit code %s", self.label, self.exit_code)
        return self.FAILURES.crashed

    def ended_error(self) -> Exception:
        """The error that says how it ended (ended_reason)."""
        return self.FAILURES.ended(self.ended_reason())

    @abstractmethod
    def _receive(self, message: object) -> None:
        """A message of the kind's own from the process (not a Reply: its state is kept
        and it goes to the request waiting for it), on the reader thread, in the order
        sent; it must not block long."""

    def _await_start(self) -> Ready:
        failures = self.FAILURES
        if not self._connection.poll(START_TIMEOUT_S):
            raise failures.error(failures.not_started.format(timeout_s=START_TIMEOUT_S))
        try:
            reply = self._connection.recv()
        except EOFError:
            self._process.join(CLOSE_TIMEOUT_S)
            raise self.ended_error() from None
        match reply:
            case Ready():
                return reply
            case Refused(reason):
                raise failures.refused(reason)
            case Failed(reason):
                raise failures.error(reason)
        raise failures.error(failures.sent_before_start.format(reply=reply))

    def _read(self) -> None:
        try:
            while True:
                message = self._connection.recv()
                self._heard_at_s = time.monotonic()
                if isinstance(message, Reply):
                    self._state = message.state
                    self._replies.put(message)
                else:
                    self._receive(message)
        except (EOFError, OSError):
            self._replies.put(None)  # a request waiting for its reply fails now

    def _stop_process(self, wait_s: float = CLOSE_TIMEOUT_S) -> None:
        """Wait ``wait_s`` [s] for the process to end, then kill it."""
        self._process.join(wait_s)
        if self._process.is_alive():
            self._process.kill()
            self._process.join()
