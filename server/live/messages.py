"""The messages between the web server and a live session's process, besides every
simulation process's own (server/simprocess/messages.py), and how many may be on their
way: input is acknowledged, so that it never fills the pipe.

A study trial's log comes back in messages of its own (server/live/trial_log.py)."""

from __future__ import annotations

from dataclasses import dataclass

from server.live.client_report import ClientReport
from server.live.pending_input import InputHandOver
from server.simprocess.messages import Reply, Request, State

SEND_WINDOW = 8
"""Input messages on their way to the session (sent, not yet acknowledged) before
further input waits, merged, for an acknowledgement. The pipe holds about 270."""
ACK_EVERY = SEND_WINDOW // 2
"""The session acknowledges input with each state update, and at once when it has
taken this many since: a page's 60 to 180 messages a second need no message more,
and a burst goes on as fast as the session takes it."""


# server -> session
@dataclass(frozen=True)
class Input:
    hand_over: InputHandOver


@dataclass(frozen=True)
class Client:
    report: ClientReport
    arrival_s: float


@dataclass(frozen=True)
class Shown:
    """The page's 3D view has drawn (it arrived at ``arrival_s``, time.monotonic() [s]):
    a study trial's clock starts. Sent outside the input window (once a page)."""

    arrival_s: float


@dataclass(frozen=True)
class Watched:
    """How many views of the session are relayed to its viser server now, sent at each
    one that opens or closes (outside the input window): the session makes display
    frames only while one is (server/live/viewer.py). The web server counts them
    because viser cannot: it counts a client only once the client has reported its
    camera, which the second view's relay never passes on."""

    views: int


@dataclass(frozen=True)
class Reset(Request):
    seed: int | None
    noise: bool


# session -> server
@dataclass(frozen=True)
class Update:
    state: State
    taken: int  # input messages the session has taken from the pipe so far


@dataclass(frozen=True)
class Taken:
    """Input messages the session has taken from the pipe so far (between updates)."""

    inputs: int


@dataclass(frozen=True)
class ResetDone(Reply):
    """The reply to a Reset: the state at the new trial's start."""
