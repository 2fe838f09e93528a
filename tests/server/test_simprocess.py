"""The one simulation-process type: a kind gives its messages and its step, the handle
starts it from the fork server, asks it, and tells a closed, crashed or hung process
apart. A kind with no simulator in it (a counter), so that only the seam is tested."""

import os
import re
import signal
from dataclasses import dataclass
from multiprocessing.connection import Connection

import pytest

from server.simprocess.child import Simulation, run
from server.simprocess.handle import Failures, SimProcess
from server.simprocess.messages import Refused, Reply, Request, State
from tests.waiting import until


@dataclass(frozen=True)
class Count(Request):
    by: int


@dataclass(frozen=True)
class Counted(Reply):
    pass


@dataclass(frozen=True)
class Now:
    state: State


class Counter(Simulation):
    viewer_port = None

    def __init__(self) -> None:
        self.count = 0

    def state(self) -> State:
        return {"count": self.count, "pid": os.getpid()}

    def update(self) -> Now:
        return Now(self.state())

    def apply(self, message: Count) -> Counted:
        self.count += message.by
        return Counted(message.number, self.state())

    def close(self) -> None:
        pass


def serve_counter(connection: Connection, refuse: str | None) -> None:
    if refuse is not None:
        connection.send(Refused(refuse))
        return
    run(connection, Counter())


class CounterError(Exception):
    pass


class CounterRefusedError(CounterError):
    pass


class CounterProcess(SimProcess):
    FAILURES = Failures(
        error=CounterError,
        refused=CounterRefusedError,
        ended=CounterError,
        not_started="the counter did not start within {timeout_s:.0f} s",
        sent_before_start="the counter sent {reply!r} first",
        hung="The counter stopped responding.",
        crashed="The counter stopped unexpectedly.",
    )

    def __init__(self, *, refuse: str | None = None, silence_timeout_s: float | None = None) -> None:
        self.updates = 0
        super().__init__(
            serve_counter, (refuse,), name="counter", label="counter", silence_timeout_s=silence_timeout_s
        )

    def count(self, by: int) -> State:
        return self.ask(lambda number: Count(number, by)).state

    def _receive(self, message: object) -> None:
        if isinstance(message, Now):
            self._state = message.state
            self.updates += 1


def test_a_kind_is_asked_in_its_own_process_and_its_state_comes_back():
    counter = CounterProcess()
    try:
        assert counter.state()["pid"] == counter.pid != os.getpid(), "it runs in a process of its own"
        assert [counter.count(by) for by in (1, 2, 3)] == [
            {"count": c, "pid": counter.pid} for c in (1, 3, 6)
        ], "each reply is its own request's, in order"
        until(lambda: counter.updates >= 2)
        assert counter.state()["count"] == 6, "the updates carry the state between requests"
        assert not counter.ended
    finally:
        counter.close("The test is over.")
    assert counter.ended
    with pytest.raises(CounterError, match=re.escape("The test is over.")):
        counter.count(1)


def test_what_a_kind_refuses_at_its_start_is_its_refused_error():
    with pytest.raises(CounterRefusedError, match="no such counter"):
        CounterProcess(refuse="no such counter")


def test_a_crashed_process_is_ended_and_says_so():
    counter = CounterProcess()
    try:
        os.kill(counter.pid, signal.SIGKILL)
        until(lambda: counter.ended)
        with pytest.raises(CounterError, match=re.escape("The counter stopped unexpectedly.")):
            counter.count(1)
    finally:
        counter.close("The test is over.")


def test_a_silent_process_is_hung_only_for_a_kind_with_a_silence_timeout():
    patient, strict = CounterProcess(), CounterProcess(silence_timeout_s=0.5)
    try:
        for counter in (patient, strict):
            os.kill(counter.pid, signal.SIGSTOP)  # alive, but says nothing
        until(lambda: strict.ended)
        assert str(strict.ended_error()) == "The counter stopped responding."
        assert not patient.ended, "without a silence timeout, silence alone ends nothing"
    finally:
        strict.close("The test is over.")
        os.kill(patient.pid, signal.SIGCONT)
        patient.close("The test is over.")
    assert strict.exit_code == -signal.SIGKILL, "a hung process is killed when closed"
    assert patient.exit_code == 0, "one that answers ends by itself"
