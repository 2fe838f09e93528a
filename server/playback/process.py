"""A playback's process, and the web server's handle on it.

Re-simulating is the work of a live session's process, not of the web server's: a
five-minute trial is 30 000 ticks of 0.3 to 1 ms each. Each playback runs in a process
of its own (server/simprocess), forked from the live sessions' fork server (which has
MuJoCo, the controllers and viser loaded), at a lower CPU priority than the live
sessions (PLAYBACK_NICE): a replay never slows a running trial down. What runs there
is server/playback/player.py.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, cast

from server.playback.clock import PlaybackInputError
from server.playback.messages import Control, Controlled, Update
from server.playback.player import serve
from server.replay import ReplaySpec
from server.simprocess.handle import Failures, SimProcess
from server.simprocess.messages import State

if TYPE_CHECKING:
    from server.playback.resimulation import StoredBatch

PLAYBACK_NICE = 10
"""How much lower a playback's CPU priority is than the web server's and the live
sessions' (os.nice): its re-simulation takes a core while it runs, a trial's must not wait."""


class PlaybackError(Exception):
    """A playback that could not start, or that has ended; the message says why, for people."""


class Playback(SimProcess):
    """The web server's handle on one playback's process. Thread-safe. It has ended when
    it was closed or its process has ended (its silence alone does not end it)."""

    FAILURES = Failures(
        error=PlaybackError,
        refused=PlaybackError,
        ended=PlaybackError,
        not_started="The playback did not start within {timeout_s:.0f} s.",
        sent_before_start="The playback sent {reply!r} before it started.",
        hung="The playback is not responding.",
        crashed="The playback's process has ended.",
    )

    def __init__(
        self,
        token: str,
        trial_id: int,
        spec: ReplaySpec,
        batches: list[StoredBatch],
        *,
        viewer: bool,
        display_hz: float,
    ) -> None:
        """Start the playback's process and wait until its trial is ready to play (its
        scene built, tick 0 re-simulated); raises PlaybackError if it cannot start
        (a log that is not whole, a scene or system not known)."""
        self.token, self.trial_id = token, trial_id
        super().__init__(
            serve,
            (spec, batches, viewer, display_hz),
            name=f"playback-{trial_id}",
            label=f"playback of trial {trial_id}",
            nice=PLAYBACK_NICE,
        )
        self.duration_s = float(self.state()["duration_s"])

    def control(self, action: str, value: float | None = None) -> State:
        """Apply a control (Control's actions) and return the state after it. A control the
        playback does not take raises PlaybackInputError and changes nothing; one that has
        ended raises PlaybackError."""
        reply = cast(Controlled, self.ask(lambda number: Control(number, action, value)))
        if reply.refused is not None:
            raise PlaybackInputError(reply.refused)
        return reply.state

    def close(self, reason: str = "This playback was closed.") -> None:
        super().close(reason)

    def _receive(self, message: object) -> None:
        if isinstance(message, Update):
            self._state = message.state
