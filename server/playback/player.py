"""What runs in a playback's process: the trial re-simulated, played, served on its pipe.

In it, one thread re-simulates the trial from its start to its end, as fast as it
can; another moves the playhead (server/playback/clock.py) and sends the view a frame
of the tick at it, display_hz times a second, through a viser server on loopback that
the web server relays. The process's main thread serves the pipe
(server/simprocess/child.py): the state goes to the server every STATE_PERIOD_S, and
at once in reply to each control.
"""

from __future__ import annotations

import logging
import threading
import time
from multiprocessing.connection import Connection
from typing import TYPE_CHECKING

from controllers import ControllerError
from scenes import SceneError
from server.playback.clock import PlaybackInputError, PlayClock
from server.playback.messages import Control, Controlled, Update
from server.replay import ReplaySpec
from server.simprocess.child import Simulation, run
from server.simprocess.messages import Failed, State
from study.ticklog import TickLogError

if TYPE_CHECKING:
    from server.live.viewer import SceneViewer
    from server.playback.resimulation import Resimulation, StoredBatch

log = logging.getLogger(__name__)


def serve(
    connection: Connection, spec: ReplaySpec, batches: list[StoredBatch], viewer: bool, display_hz: float
) -> None:
    """The playback's end of the pipe: re-simulate, play, apply the controls the server
    sends and send the state back, until the server closes it or goes away."""
    from server.playback.resimulation import Resimulation

    try:
        resimulation = Resimulation(spec, batches)
        resimulation.advance()  # tick 0 at least: there is always a frame to show
    except (TickLogError, SceneError, ControllerError) as error:
        connection.send(Failed(f"This trial cannot be replayed: {error}"))
        return
    run(connection, Player(resimulation, viewer=viewer, display_hz=display_hz))


class Player(Simulation):
    """A re-simulation played: its run thread, its playhead and its view (in the
    playback's process). Thread-safe."""

    def __init__(self, run: Resimulation, *, viewer: bool, display_hz: float) -> None:
        import mujoco

        from server.live.viewer import SceneViewer

        self.run = run
        self.clock = PlayClock(run.ticks, run.teleop.control_dt_s)
        self.display_dt_s = 1.0 / display_hz
        self._lock = threading.Lock()  # the clock
        self._stop = threading.Event()
        self.failed: str | None = None
        """Why the re-simulation stopped before the log's end (None: it did not)."""
        self._data = mujoco.MjData(run.model)  # the view's own pose, apart from the run's
        run.show(0, self._data)
        self.viewer: SceneViewer | None = SceneViewer(run.model, self._data, display_hz) if viewer else None
        self.viewer_port = None if self.viewer is None else self.viewer.port
        self._shown = -1
        self._advanced_s = time.monotonic()  # the playhead was last moved on then
        self._threads = [
            threading.Thread(target=self._simulate, name="resimulate", daemon=True),
            threading.Thread(target=self._play, name="play", daemon=True),
        ]
        for thread in self._threads:
            thread.start()

    def _catch_up(self, now_s: float) -> None:
        """Move the playhead on to ``now_s`` [s, monotonic] (call with the lock held)."""
        self.clock.advance(now_s - self._advanced_s, self.run.done)
        self._advanced_s = now_s

    def apply(self, message: Control) -> Controlled:
        """Apply a control; the reply, with the state after it."""
        refused = self.control(message)
        return Controlled(message.number, self.state(), refused)

    def update(self) -> Update:
        return Update(self.state())

    def control(self, control: Control) -> str | None:
        """Apply a control, at the playhead where it is now (not at the last frame's);
        why it was refused (None: it was applied)."""
        with self._lock:
            self._catch_up(time.monotonic())
            try:
                if control.action == "play":
                    self.clock.play()
                elif control.action == "pause":
                    self.clock.pause()
                elif control.action == "seek" and control.value is not None:
                    self.clock.seek(control.value)
                elif control.action == "speed" and control.value is not None:
                    self.clock.set_speed(control.value)
                else:
                    return (
                        f"unknown control {control.action!r}: play, pause, seek (a time) or speed (a factor)"
                    )
            except PlaybackInputError as error:
                return str(error)
        return None

    def state(self) -> State:
        run = self.run
        done = run.done
        with self._lock:
            clock = self.clock
            shown = clock.shown_tick(done)
            state = {
                "playing": clock.playing,
                "speed": clock.speed,
                "target_s": round(clock.t_s, 6),
                "waiting": clock.waiting(done),
            }
        logged = run.logged(shown)
        return state | {
            "tick": shown,
            "t_s": logged.t_s,
            "duration_s": run.duration_s,
            "ticks": run.ticks,
            "simulated": done,
            "finished": run.finished,
            "failed": self.failed,
            "error_m": float(run.error_m[shown]),
            "max_error_m": run.max_error_m,
            "logged": logged.as_dict(),
            "frames_sent": None if self.viewer is None else self.viewer.frames_sent,
        }

    def close(self) -> None:
        self._stop.set()
        for thread in self._threads:
            thread.join(timeout=1.0)
        if self.viewer is not None:
            self.viewer.close()

    def _simulate(self) -> None:
        try:
            while not self._stop.is_set() and self.run.advance():
                pass
        except Exception as error:  # a log that stops making sense: say so, keep what is done
            log.exception("the playback's re-simulation stopped at tick %d", self.run.done)
            self.failed = f"the re-simulation stopped at tick {self.run.done}: {error}"

    def _play(self) -> None:
        from server.live.viewer import frame_of

        while not self._stop.wait(self.display_dt_s):
            now = time.monotonic()
            with self._lock:
                self._catch_up(now)
                tick = self.clock.shown_tick(self.run.done)
            if tick != self._shown and self.viewer is not None:
                overlays = self.run.show(tick, self._data)
                self.viewer.offer(frame_of(self._data, overlays, self.viewer.cue_finder), now)
            self._shown = tick
