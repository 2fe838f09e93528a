"""The messages every kind of simulation process sends on its pipe, besides its own.

A process starts by sending Ready (or Refused, or Failed, and ends); the server ends
it with Close. A Request numbered by the server's handle is answered by a Reply with
the same number and the state after it."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

State = dict[str, Any]
"""A process's state, as it sends it (a live session's: a `pointandgo drive` record and
the loop's health; a replay's: its playhead and the log there)."""


# process -> server, once, as it starts
@dataclass(frozen=True)
class Ready:
    viewer_port: int | None
    state: State


@dataclass(frozen=True)
class Refused:
    """Names the registries do not know."""

    reason: str


@dataclass(frozen=True)
class Failed:
    """Any other reason the process could not start."""

    reason: str


# server -> process
@dataclass(frozen=True)
class Close:
    pass


@dataclass(frozen=True)
class Request:
    """A message the process answers with a Reply: ``number`` comes back with it."""

    number: int


# process -> server
@dataclass(frozen=True)
class Reply:
    """The answer to the Request numbered ``number``, with the ``state`` after it."""

    number: int
    state: State
