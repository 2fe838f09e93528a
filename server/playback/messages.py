"""The messages between the web server and a playback's process, besides every
simulation process's own (server/simprocess/messages.py)."""

from __future__ import annotations

from dataclasses import dataclass

from server.simprocess.messages import Reply, Request, State


# server -> playback
@dataclass(frozen=True)
class Control(Request):
    """``action``: "play", "pause", "seek" (``value``: the time [s]) or "speed" (``value``:
    the factor); ``number`` comes back with the reply."""

    action: str
    value: float | None = None


# playback -> server
@dataclass(frozen=True)
class Update:
    state: State


@dataclass(frozen=True)
class Controlled(Reply):
    """The reply to a control: the state after it, or why it was refused (nothing changed)."""

    refused: str | None = None
