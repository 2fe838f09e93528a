"""What runs in a live session's process: its session loop, served on its pipe.

The loop (server/live/loop.py) runs on its own thread; the process's main thread
serves the pipe (server/simprocess/child.py): it hands the input that comes to the
loop's latch, acknowledges it (with each state update, or at once after ACK_EVERY),
starts a study trial's clock at the page's report that its view has drawn or at the
first input (server/live/loop.py), tells the view how many watch it, answers resets,
and sends a study trial's log as it is made.
"""

from __future__ import annotations

import math
import sys
from multiprocessing.connection import Connection
from typing import TYPE_CHECKING, Any

from controllers import MODES, ControllerError, ControlSettings
from scenes import SceneError
from server.live.messages import ACK_EVERY, Client, Input, Reset, ResetDone, Shown, Taken, Update, Watched
from server.live.trial_log import TrialLogSender, TrialSpec
from server.settings import Settings
from server.simprocess.child import Simulation, run
from server.simprocess.messages import Failed, Refused, State

if TYPE_CHECKING:
    from server.live.loop import SessionLoop


def serve(
    connection: Connection,
    scene: str,
    system: str,
    settings: Settings,
    seed: int | None = None,
    modes: tuple[str, ...] = MODES,
    scene_options: dict[str, Any] | None = None,
    control: ControlSettings | None = None,
    trial: TrialSpec | None = None,
) -> None:
    """A session's end of the pipe: run the loop, apply what the server sends, send the
    state back (and a trial's log), until the server closes the session or goes
    away. Exits (SystemExit) if the control loop stops by itself."""
    # Imported here, not at the top: the fork server preloads it for the sessions,
    # and the web server, which imports this module too, needs none of it (trimesh
    # and the viewer cost it some 30 MB).
    from server.live.loop import SessionLoop

    try:
        loop = SessionLoop(
            scene,
            system,
            settings,
            seed=seed,
            modes=modes,
            viewer=settings.viewer,
            scene_options=scene_options,
            control=control,
            trial=trial,
        )
    except (SceneError, ControllerError) as error:
        connection.send(Refused(str(error)))
        return
    except Exception as error:
        connection.send(Failed(f"the live session could not start: {error}"))
        raise
    loop.start()
    run(connection, PipedSession(loop))


class PipedSession(Simulation):
    """A running SessionLoop as its pipe sees it: input in, acknowledged; resets
    answered; its state, and a trial's log, out."""

    def __init__(self, loop: SessionLoop) -> None:
        self.loop = loop
        self.viewer_port = loop.viewer.port if loop.viewer else None
        self._log = TrialLogSender(loop.recording) if loop.recording is not None else None
        self._taken = self._acknowledged = 0

    @property
    def running(self) -> bool:
        return self.loop.running  # if its control thread died, the process ends: the server sees it

    @property
    def next_due_s(self) -> float:
        return math.inf if self._log is None else self._log.next_batch_s

    def state(self) -> State:
        return self.loop.state()

    def apply(self, message: Input | Client | Shown | Watched | Reset) -> ResetDone | None:
        match message:
            case Input(h):
                self.loop.latch.put(h.sample, h.arrival_s, h.pressed, h.changed_s)
                self.loop.begin(h.arrival_s, by="input")  # after the latch: the first tick takes it
                self._taken += 1
            case Shown(arrival_s):  # not counted: it does not go through the input window
                self.loop.begin(arrival_s, by="view")
            case Watched(views) if self.loop.viewer is not None:
                self.loop.viewer.watchers = views
            case Client(report, arrival_s):
                self.loop.report_client(report, arrival_s)
                self._taken += 1
            case Reset(number, seed, noise):
                self.loop.reset(seed=seed, noise=noise)
                return ResetDone(number, self.loop.state())
        return None

    def update(self) -> Update:
        self._acknowledged = self._taken
        return Update(self.loop.state(), self._taken)

    def settle(self) -> Taken | None:
        if self._taken - self._acknowledged < ACK_EVERY:
            return None
        self._acknowledged = self._taken
        return Taken(self._taken)

    def due(self) -> list[object]:
        return [] if self._log is None else list(self._log.due())

    def stopped(self) -> None:
        sys.exit("the session's control loop has stopped (its error is above)")

    def close(self) -> None:
        self.loop.close()
