"""A simulation process's own side: its main function, and the loop that serves its pipe.

The loop sends Ready, then applies what the server sends as it comes, sends the
simulation's state every STATE_PERIOD_S and whatever else of its own is due, until the
server closes it (Close) or goes away (the pipe's end), or the simulation stops by
itself. What a kind does with its messages is its ``Simulation``.
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from multiprocessing.connection import Connection
from typing import Any

from server.simprocess.messages import Close, Ready, State

STATE_PERIOD_S = 0.05
"""A process sends its state to the server this often (a live session's HUD shows it at
10 Hz)."""


class Simulation(ABC):
    """What a kind of simulation process does in its process: the loop (``run``) calls
    it on the process's main thread."""

    viewer_port: int | None
    """Its viser server on loopback (None: no view)."""

    @property
    def running(self) -> bool:
        """Whether it goes on; when not, the loop ends, with ``stopped``."""
        return True

    @property
    def next_due_s(self) -> float:
        """When it next has something of its own to send (``due``) [s, time.monotonic()]."""
        return math.inf

    @abstractmethod
    def state(self) -> State:
        """Its state (sent in Ready)."""

    @abstractmethod
    def update(self) -> object:
        """Its state update, sent every STATE_PERIOD_S."""

    @abstractmethod
    def apply(self, message: Any) -> object | None:
        """Apply a message from the server (any but Close); what to answer (None: nothing)."""

    def settle(self) -> object | None:
        """What to send after the messages waiting were applied, when no update was due
        (None: nothing)."""
        return None

    def due(self) -> list[object]:
        """What of its own is due now (at ``next_due_s``), to send in order."""
        return []

    def stopped(self) -> None:  # noqa: B027 (nothing to do, unless the kind says so)
        """It stopped running by itself (``running`` False)."""

    @abstractmethod
    def close(self) -> None:
        """Free what it holds (its threads, its view); the loop has ended."""


def main(serve: Callable[..., None], nice: int, connection: Connection, *args: Any) -> None:
    """A simulation process's main function: ``serve(connection, *args)`` at a CPU
    priority ``nice`` lower."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the server's; it closes its processes
    if nice:
        os.nice(nice)
    # Its standard output would carry only viser's banner at each start and stop (printed
    # whatever `verbose` says); errors still go to standard error.
    with open(os.devnull, "w") as nowhere, contextlib.redirect_stdout(nowhere):
        serve(connection, *args)


def run(connection: Connection, simulation: Simulation) -> None:
    """The process's end of the pipe: say Ready, then serve the simulation until the
    server closes it or goes away (returns), or it stops running (``stopped``, then
    returns). The simulation is closed at the end either way."""
    try:
        connection.send(Ready(simulation.viewer_port, simulation.state()))
        next_update = time.monotonic() + STATE_PERIOD_S
        while simulation.running:
            for message in simulation.due():
                connection.send(message)
            timeout = max(0.0, min(next_update, simulation.next_due_s) - time.monotonic())
            while connection.poll(timeout):  # everything waiting, then at most one more message
                timeout = 0.0
                message = connection.recv()
                if isinstance(message, Close):
                    return
                reply = simulation.apply(message)
                if reply is not None:
                    connection.send(reply)
            if time.monotonic() >= next_update:
                connection.send(simulation.update())
                next_update = time.monotonic() + STATE_PERIOD_S
            elif (settled := simulation.settle()) is not None:
                connection.send(settled)
        simulation.stopped()
    except (EOFError, OSError):
        return  # the server has gone
    finally:
        simulation.close()
