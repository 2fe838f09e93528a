"""A playback's process, and the web server's handle on it.

Re-simulating is the work of a live session's process, not of the web server's: a
five-minute trial is 30 000 ticks of 0.3 to 1 ms each. Each playback runs in a process
of its own, forked from the live sessions' fork server (which has MuJoCo, the
controllers and viser loaded), at a lower CPU priority than the live sessions
(PLAYBACK_NICE): a replay never slows a running trial down. In it, one thread
re-simulates the trial from its start to its end, as fast as it can; another moves
the playhead (server/playback/clock.py) and sends the view a frame of the tick at
it, display_hz times a second, through a viser server on loopback that the web
server relays. The state goes to the server every STATE_PERIOD_S, and at once in
reply to each control.
"""

from __future__ import annotations

import contextlib
import logging
import os
import queue
import signal
import threading
import time
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import TYPE_CHECKING, Any

from controllers import ControllerError
from scenes import SceneError
from server.live.session import PROCESSES, no_main_module
from server.playback.clock import PlaybackInputError, PlayClock
from server.replay import ReplaySpec
from study.ticklog import TickLogError

if TYPE_CHECKING:
    from server.live.viewer import SceneViewer
    from server.playback.resimulation import Resimulation, StoredBatch

log = logging.getLogger(__name__)

STATE_PERIOD_S = 0.05
"""The playback sends its state this often (as a live session does)."""
START_TIMEOUT_S = 60.0
"""Longest wait for a playback to start (building the scene: a fraction of a second;
the first start after the server's may wait for the fork server's imports)."""
REPLY_TIMEOUT_S = 5.0
CLOSE_TIMEOUT_S = 2.0
PLAYBACK_NICE = 10
"""How much lower a playback's CPU priority is than the web server's and the live
sessions' (os.nice): its re-simulation takes a core while it runs, a trial's must not wait."""

State = dict[str, Any]


class PlaybackError(Exception):
    """A playback that could not start, or that has ended; the message says why, for people."""


# server -> playback
@dataclass(frozen=True)
class Control:
    """``action``: "play", "pause", "seek" (``value``: the time [s]) or "speed" (``value``:
    the factor); ``number`` comes back with the reply."""

    number: int
    action: str
    value: float | None = None


@dataclass(frozen=True)
class Close:
    pass


# playback -> server
@dataclass(frozen=True)
class Ready:
    viewer_port: int | None
    state: State


@dataclass(frozen=True)
class Failed:
    reason: str


@dataclass(frozen=True)
class Update:
    state: State


@dataclass(frozen=True)
class Controlled:
    """The reply to a control: the state after it, or why it was refused (nothing changed)."""

    number: int
    state: State
    refused: str | None = None


class Playback:
    """The web server's handle on one playback's process. Thread-safe."""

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
        self.last_seen_s = time.monotonic()
        self._connection, theirs = PROCESSES.Pipe()
        self._process = PROCESSES.Process(
            target=_playback_process,
            args=(theirs, spec, batches, viewer, display_hz),
            name=f"playback-{trial_id}",
            daemon=True,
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
        """The playback's viser server on loopback (None: no view)."""
        self._state = ready.state
        self.duration_s = float(ready.state["duration_s"])
        self._end_reason: str | None = None
        self._send_lock = threading.Lock()
        self._control_lock = threading.Lock()
        self._controls = 0
        self._replies: queue.SimpleQueue[Controlled | None] = queue.SimpleQueue()
        self._reader = threading.Thread(target=self._read, name=f"playback-reader-{trial_id}", daemon=True)
        self._reader.start()

    @property
    def ended(self) -> bool:
        return self._end_reason is not None or not self._process.is_alive()

    def touch(self) -> None:
        """Someone is still watching (a request or a view came in)."""
        self.last_seen_s = time.monotonic()

    def state(self) -> State:
        """The latest state the playback sent (at most STATE_PERIOD_S old while it runs)."""
        return self._state

    def control(self, action: str, value: float | None = None) -> State:
        """Apply a control (Control's actions) and return the state after it. A control the
        playback does not take raises PlaybackInputError and changes nothing; one that has
        ended raises PlaybackError."""
        with self._control_lock:
            self._controls += 1
            number = self._controls
            self._send(Control(number, action, value))
            deadline = time.monotonic() + REPLY_TIMEOUT_S
            while True:
                try:
                    reply = self._replies.get(timeout=max(0.0, deadline - time.monotonic()))
                except queue.Empty:
                    raise PlaybackError("The playback is not responding.") from None
                if reply is None:
                    raise PlaybackError(self.ended_reason())
                if reply.number == number:
                    break
        if reply.refused is not None:
            raise PlaybackInputError(reply.refused)
        return reply.state

    def close(self, reason: str = "This playback was closed.") -> None:
        if self._end_reason is None:
            self._end_reason = reason
        with contextlib.suppress(PlaybackError):
            self._send(Close())
        self._stop_process()
        if threading.current_thread() is not self._reader:
            self._reader.join(CLOSE_TIMEOUT_S)
        self._connection.close()

    def ended_reason(self) -> str:
        if self._end_reason is not None:
            return self._end_reason
        return "The playback's process has ended."

    def _send(self, message: Control | Close) -> None:
        with self._send_lock:
            try:
                self._connection.send(message)
            except (OSError, ValueError):
                raise PlaybackError(self.ended_reason()) from None

    def _await_start(self) -> Ready:
        if not self._connection.poll(START_TIMEOUT_S):
            raise PlaybackError(f"The playback did not start within {START_TIMEOUT_S:.0f} s.")
        try:
            reply = self._connection.recv()
        except EOFError:
            raise PlaybackError("The playback's process ended as it started.") from None
        if isinstance(reply, Failed):
            raise PlaybackError(reply.reason)
        if not isinstance(reply, Ready):
            raise PlaybackError(f"The playback sent {reply!r} before it started.")
        return reply

    def _read(self) -> None:
        try:
            while True:
                message = self._connection.recv()
                if isinstance(message, Update):
                    self._state = message.state
                elif isinstance(message, Controlled):
                    self._state = message.state
                    self._replies.put(message)
        except (EOFError, OSError):
            self._replies.put(None)

    def _stop_process(self) -> None:
        self._process.join(CLOSE_TIMEOUT_S)
        if self._process.is_alive():
            self._process.kill()
            self._process.join()


def _playback_process(*args: Any) -> None:
    """The playback process's main function (as a live session's: Ctrl-C is the server's,
    and viser's banner goes nowhere)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.nice(PLAYBACK_NICE)
    with open(os.devnull, "w") as nowhere, contextlib.redirect_stdout(nowhere):
        serve(*args)


def serve(
    connection: Connection, spec: ReplaySpec, batches: list[StoredBatch], viewer: bool, display_hz: float
) -> None:
    """The playback's end of the pipe: re-simulate, play, apply the controls the server
    sends and send the state back, until the server closes it or goes away."""
    from server.playback.resimulation import Resimulation

    try:
        run = Resimulation(spec, batches)
        run.advance()  # tick 0 at least: there is always a frame to show
    except (TickLogError, SceneError, ControllerError) as error:
        connection.send(Failed(f"This trial cannot be replayed: {error}"))
        return
    player = Player(run, viewer=viewer, display_hz=display_hz)
    try:
        connection.send(Ready(player.viewer_port, player.state()))
        next_update = time.monotonic() + STATE_PERIOD_S
        while True:
            if connection.poll(max(0.0, next_update - time.monotonic())):
                message = connection.recv()
                if isinstance(message, Close):
                    return
                if isinstance(message, Control):
                    refused = player.apply(message)
                    connection.send(Controlled(message.number, player.state(), refused))
            if time.monotonic() >= next_update:
                connection.send(Update(player.state()))
                next_update = time.monotonic() + STATE_PERIOD_S
    except (EOFError, OSError):
        return  # the server has gone
    finally:
        player.close()


class Player:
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
        self._shown = -1
        self._advanced_s = time.monotonic()  # the playhead was last moved on then
        self._threads = [
            threading.Thread(target=self._simulate, name="resimulate", daemon=True),
            threading.Thread(target=self._play, name="play", daemon=True),
        ]
        for thread in self._threads:
            thread.start()

    @property
    def viewer_port(self) -> int | None:
        return None if self.viewer is None else self.viewer.port

    def _catch_up(self, now_s: float) -> None:
        """Move the playhead on to ``now_s`` [s, monotonic] (call with the lock held)."""
        self.clock.advance(now_s - self._advanced_s, self.run.done)
        self._advanced_s = now_s

    def apply(self, control: Control) -> str | None:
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
                self.viewer.offer(frame_of(self._data, overlays), now)
            self._shown = tick
