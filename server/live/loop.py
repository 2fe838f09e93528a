"""A session loop: one scene and one control system, stepped in real time.

Each live session runs one in a process of its own (server/live/session.py).
The control loop runs in its own thread at the control rate (physics in
2 ms steps in between). It keeps to the wall clock: when a tick runs late
the next ones run back to back until simulated time has caught up, and only
if it falls more than MAX_LAG_S behind (an overloaded machine) does it give
up the lost time, counted in ``slips``; a study trial logs the time given up (a
``slowed`` event: its simulated time, the completion time, ran slower than real
time by that much). Display frames, not physics, are
what a slow viewer loses; a view that nobody watches is offered none.

A study trial's session records every tick from the trial's start (the
control thread keeps each Tick; the session's main thread takes them in
batches, server/live/session.py) and ends the trial itself: at the first tick
of success, or when the trial's simulated time reaches its time limit. After
the end the arm holds where it is and input is ignored.

A study trial's clock starts when the participant can see the scene (``begin``):
at its page's report that the 3D view has drawn, or at the first input (a client
without a view; a page sends none before its view has drawn). Until then the loop
does not tick: the arm stands at its start pose (tick 0), no time passes and nothing
more is recorded. A view that loads for a minute on a slow computer would otherwise
count in the trial's completion time, differently on each participant's computer.
A sandbox session's clock starts with the loop.

A study trial's view shows no guide arrows of its control system (``TrialSpec.guides``):
Point and Go alone has them, and the paper's participants saw only the real gripper, so
they would tell one system's participants more than the others'. A sandbox session,
which names its systems anyway, shows them.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from typing import Any

import numpy as np

from controllers import MODES, ControlSettings, JoystickSample, Overlay, make_system
from scenes import make_scene
from server.live.cameras import ABOVE, seat
from server.live.client_report import MAX_LAYOUT_EVENTS, ClientHealth, ClientReport
from server.live.input_latch import InputLatch
from server.live.trial_log import TrialSpec
from server.live.viewer import SceneViewer, frame_of
from server.settings import Settings
from server.teleop import Teleoperation, Tick

MAX_LAG_S = 0.25
"""Behind the wall clock by more than this, the loop gives the time up."""
RATE_WINDOW_S = 1.0
"""The real-time factor is measured over the last second."""
TICK_COST_SAMPLES = 500
TIME_LIMIT_EPS_S = 1e-9
"""Simulated time is a sum of control steps: the limit is reached within its rounding."""
START_POLL_S = 0.05
"""A trial waiting for its start looks this often whether its loop was stopped."""
HOLD = JoystickSample(present=False)
"""The sample a trial's arm gets after the trial's end: nobody at the stick, so it holds."""


class TrialRecording:
    """The ticks of a study trial not yet taken, and how the trial ended. The control
    thread adds; the session's main thread takes. Thread-safe."""

    def __init__(self, spec: TrialSpec, start: Tick) -> None:
        """``start``: the trial's start (tick 0); the trial's clock starts at ``begin``."""
        self.spec = spec
        self._lock = threading.Lock()
        self._pending: list[tuple[int, Tick]] = [(0, start)]
        self._first_s: float | None = None  # when the first pending tick ran [s, monotonic]
        self.ticks = 1
        """Ticks recorded so far, the start included."""
        self.outcome: str | None = None
        """"success" or "timeout" once the trial is over (None while it runs)."""
        self._last_t = start.t
        self._notes: list[dict[str, Any]] = []
        self._layout: str | None = None
        self._layouts = 0  # view events noted
        self.shown: dict[str, Any] | None = None
        """Once the clock has started: the ``view_shown`` event's detail, ``wait_s`` [s,
        wall clock] from the session's start and ``by`` ("view" or "input")."""

    @property
    def started(self) -> bool:
        return self.shown is not None

    def begin(self, wait_s: float, by: str) -> bool:
        """The participant can see the scene, ``wait_s`` [s] after the session started
        (``by`` the page's report, "view", or the first input, "input"): the clock
        starts. False if it had already (a reloaded page's report changes nothing)."""
        with self._lock:
            if self.shown is not None:
                return False
            self.shown = {"wait_s": round(max(0.0, wait_s), 3), "by": by}
            return True

    @property
    def over(self) -> bool:
        return self.outcome is not None

    def add(self, tick: Tick, now_s: float) -> None:
        """A tick of the running trial, run at ``now_s`` [s, monotonic]; ends the trial
        on success or at the time limit."""
        with self._lock:
            if self._first_s is None:
                self._first_s = now_s
            self._pending.append((self.ticks, tick))
            self.ticks += 1
            self._last_t = tick.t
            limit = self.spec.time_limit_s
            if tick.task.success:
                self.outcome = "success"
            elif limit is not None and tick.t >= limit - TIME_LIMIT_EPS_S:
                self.outcome = "timeout"

    def note_layout(self, layout: str, cameras: dict[str, Any]) -> None:
        """The page shows its views laid out as ``layout`` (client_report.LAYOUTS) now:
        a ``view`` event at the last tick recorded, if the layout is new (the first one
        with the ``cameras`` it shows; none once the trial is over, nor after
        MAX_LAYOUT_EVENTS)."""
        with self._lock:
            if layout == self._layout or self.outcome is not None or self._layouts == MAX_LAYOUT_EVENTS:
                return
            self._layouts += 1
            detail: dict[str, Any] = {"layout": layout}
            if self._layout is None:
                detail["cameras"] = cameras
            self._layout = layout
            self._notes.append({"tick": self.ticks - 1, "t": self._last_t, "kind": "view", "detail": detail})

    def note_given_up(self, lost_s: float) -> None:
        """The loop has given up ``lost_s`` [s] of wall time, fallen too far behind (the
        trial's simulated time ran that much slower than real time): a ``slowed`` event
        at the last tick recorded, if the trial's clock runs (none once it is over)."""
        with self._lock:
            if self.shown is None or self.outcome is not None:
                return
            detail = {"given_up_s": round(lost_s, 3)}
            self._notes.append(
                {"tick": self.ticks - 1, "t": self._last_t, "kind": "slowed", "detail": detail}
            )

    def take_notes(self) -> list[dict[str, Any]]:
        """The events noted (note_layout, note_given_up) since the last take."""
        with self._lock:
            notes, self._notes = self._notes, []
        return notes

    def take(self) -> tuple[list[dict[str, Any]], float]:
        """The records added since the last take (``tick`` numbered from the trial's
        start, ``present`` added), and when the first of them ran [s, monotonic] (the
        start counts as run with the first tick after it: the loop's clock starts there)."""
        with self._lock:
            pending, self._pending = self._pending, []
            first_s, self._first_s = self._first_s, None
        records = [tick.as_record() | {"tick": index} for index, tick in pending]
        return records, time.monotonic() if first_s is None else first_s


class SessionLoop:
    """A running simulation that a participant drives. Thread-safe."""

    def __init__(
        self,
        scene: str,
        system: str,
        settings: Settings,
        seed: int | None = None,
        modes: tuple[str, ...] = MODES,
        viewer: bool = False,
        scene_options: dict[str, object] | None = None,
        control: ControlSettings | None = None,
        trial: TrialSpec | None = None,
    ) -> None:
        """``viewer``: stream the scene through a viser server of its own (on loopback).
        ``scene_options`` go to the task, ``control`` to the control system; a ``trial``
        starts from its own seed and noise and is recorded (``recording``)."""
        self.scene_name, self.system_name = scene, system
        system_ = make_system(system, control, modes=modes, scene=scene)
        self.teleop = Teleoperation(
            make_scene(scene, **(scene_options or {})), system_, settings.control_dt_s
        )
        self.latch = InputLatch(settings.input_timeout_s)
        self._lock = threading.Lock()  # the teleoperation: ticks against resets
        self._stop = threading.Event()
        if trial is not None:
            seed = trial.seed
        self._latest = self.teleop.reset(seed=seed, noise=trial.noise if trial is not None else True)
        self.recording = TrialRecording(trial, self._latest) if trial is not None else None
        """The study trial this session records (None: a sandbox session)."""
        self.guides = trial is None or trial.guides
        """Whether the view draws the control system's overlays (a study trial's: no)."""
        self._instruction = self.teleop.scene.instruction
        self.trial = 1
        """The trial's number in this session: 1, then one more at each reset."""
        self._began = threading.Event()
        """Set when the clock starts (a sandbox session's: at once)."""
        if self.recording is None:
            self._began.set()
        self._opened_s = time.monotonic()
        """When the session started [s, monotonic]: a trial's wait for its view counts from here."""
        self._client_lock = threading.Lock()
        self._client = ClientHealth()
        self._client.reset(time.monotonic())
        self._window: deque[tuple[float, int]] = deque()  # (wall time, ticks run)
        self.ticks = 0
        self.slips = 0
        self.tick_costs_s: deque[float] = deque(maxlen=TICK_COST_SAMPLES)
        """Wall time of the last ticks (control, physics, task, view hand-off) [s]."""
        self._thread = threading.Thread(target=self._run, name="control", daemon=True)
        world = self.teleop.scene
        self.viewer = SceneViewer(world.model, world.data, settings.display_hz) if viewer else None
        at_seat = self.viewer.seat if self.viewer is not None else seat(world.model, world.data)
        self.cameras = {"seat": at_seat.as_record(), "above": ABOVE.as_record()}
        """Where the page's two views look from (server/live/cameras.py), for the trial's log."""

    def start(self) -> None:
        self._opened_s = time.monotonic()
        self._thread.start()

    def begin(self, arrival_s: float, by: str) -> None:
        """The participant can see the scene since ``arrival_s`` [s, monotonic] (``by``:
        "view", the page's report, or "input"): a study trial's clock starts, once (a
        sandbox session's runs already)."""
        if self.recording is not None and self.recording.begin(arrival_s - self._opened_s, by):
            with self._client_lock:  # the page's slow time counts from the trial's start
                self._client.reset(arrival_s)
            self._began.set()

    def close(self) -> None:
        """Stop the loop and wait for it (at most a second)."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=1.0)
        if self.viewer is not None:
            self.viewer.close()

    @property
    def running(self) -> bool:
        return self._thread.is_alive()

    def reset(self, seed: int | None = None, noise: bool = True) -> Tick:
        """A new trial in this session: the scene's start pose and a fresh control system
        (a study trial's session is not reset: LiveSession refuses it)."""
        with self._lock:
            self._latest = self.teleop.reset(seed=seed, noise=noise)
            self._instruction = self.teleop.scene.instruction
            self.trial += 1
        with self._client_lock:
            self._client.reset(time.monotonic())
        return self._latest

    def report_client(self, report: ClientReport, arrival_s: float) -> None:
        """What the page says about itself, arrived at ``arrival_s`` [s, monotonic]; a
        study trial records each layout of its views the page shows."""
        with self._client_lock:
            self._client.report(report, arrival_s)
        if self.recording is not None and report.layout is not None:
            self.recording.note_layout(report.layout, self.cameras)

    @property
    def latest(self) -> Tick:
        return self._latest

    def real_time_factor(self) -> float | None:
        """Simulated over wall time across the last second (1.0: real time); None before
        two ticks have run (a trial waiting for its view: not slow, not yet measured)."""
        window = list(self._window)
        if len(window) < 2 or window[-1][0] <= window[0][0]:
            return None
        (t0, n0), (t1, n1) = window[0], window[-1]
        return (n1 - n0) * self.teleop.control_dt_s / (t1 - t0)

    def state(self) -> dict[str, object]:
        """The latest tick as a `drive` record, plus the trial's instruction, what the
        system commands the gripper (0 open, 1 closed; ``gripper`` is the closure
        measured), whether the mode waits for the stick to go back to neutral after a
        switch (``waits_for_neutral``), what holds the arm back (``held_back_by``),
        whether the clock has ``started`` (a study trial's waits for its view), the
        page's reports (ClientHealth), the loop's health and the display frames sent
        (None without a view)."""
        record = self._latest.as_record()
        now = time.monotonic()
        with self._client_lock:  # not the control lock: a tick holds that
            client = self._client.as_record()
        record |= {
            "scene": self.scene_name,
            "system": self.system_name,
            "trial": self.trial,
            "started": self._began.is_set(),
            "trial_over": self.recording is not None and self.recording.over,
            "outcome": self.recording.outcome if self.recording is not None else None,
            "time_limit_s": self.recording.spec.time_limit_s if self.recording is not None else None,
            "instruction": self._instruction,
            "waits_for_neutral": self._latest.waits_for_neutral,
            "held_back_by": self._latest.held_back_by,
            "client": client,
            "real_time_factor": None if (rtf := self.real_time_factor()) is None else round(rtf, 4),
            "input_stale": self.latch.stale(now),
            "slips": self.slips,
            "tick_cost_ms": _percentiles_ms(self.tick_costs_s),
            "input_to_view_ms": _percentiles_ms(self.viewer.latencies_s) if self.viewer else None,
            "frames_sent": self.viewer.frames_sent if self.viewer else None,
        }
        return record

    def _run(self) -> None:
        if not self._await_start():
            return
        dt = self.teleop.control_dt_s
        start = time.monotonic()
        due = 0  # ticks the wall clock asks for so far
        while not self._stop.is_set():
            now = time.monotonic()
            behind = now - (start + due * dt)
            if behind < 0.0:
                self._stop.wait(-behind)
                continue
            if behind > MAX_LAG_S:
                lost = int(behind / dt)
                due += lost
                self.slips += 1
                if self.recording is not None:
                    self.recording.note_given_up(lost * dt)
            self._tick(now)
            due += 1

    def _await_start(self) -> bool:
        """Wait, the arm at its start pose and shown so, until the clock starts (False: the
        loop was stopped first)."""
        if self.viewer is not None:
            with self._lock:
                data, finder = self.teleop.scene.data, self.viewer.cue_finder
                start = frame_of(data, self._overlays(), finder)
                self.viewer.offer(start, time.monotonic())
        while not self._began.wait(START_POLL_S):
            if self._stop.is_set():
                return False
        return not self._stop.is_set()

    def _overlays(self) -> tuple[Overlay, ...]:
        """What the view draws of the control system's overlays this tick (none in a
        study trial: :attr:`guides`)."""
        return self.teleop.status.overlays if self.guides else ()

    def _tick(self, now: float) -> None:
        changed_at = self.latch.changed_at
        sample = self.latch.take(now)
        recording = self.recording
        if recording is not None and recording.over:
            sample = HOLD
        with self._lock:
            tick = self.teleop.tick(sample)
            if recording is not None and not recording.over:
                recording.add(tick, now)
            if self.viewer is not None and self.viewer.watched and self.viewer.wants_frame(now):
                data, finder = self.teleop.scene.data, self.viewer.cue_finder
                self.viewer.offer(frame_of(data, self._overlays(), finder, changed_at), now)
        self._latest = tick
        self.tick_costs_s.append(time.monotonic() - now)
        self.ticks += 1
        self._window.append((now, self.ticks))
        while self._window and now - self._window[0][0] > RATE_WINDOW_S:
            self._window.popleft()


def _percentiles_ms(samples_s: deque[float]) -> dict[str, float] | None:
    """Median and 95th percentile of recent samples, in milliseconds (None before any)."""
    samples = list(samples_s)  # a copy first: other threads append to the deque
    if not samples:
        return None
    p50, p95 = np.percentile(samples, [50, 95])
    return {"p50": round(1e3 * float(p50), 3), "p95": round(1e3 * float(p95), 3)}
