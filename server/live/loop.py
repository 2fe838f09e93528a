"""A session loop: one scene and one control system, stepped in real time.

Each live session runs one in a process of its own (server/live/session.py).
The control loop runs in its own thread at the control rate (physics in
2 ms steps in between). It keeps to the wall clock: when a tick runs late
the next ones run back to back until simulated time has caught up, and only
if it falls more than MAX_LAG_S behind (an overloaded machine) does it give
up the lost time, counted in ``slips``. Display frames, not physics, are
what a slow viewer loses.

A study trial's session records every tick from the trial's start (the
control thread keeps each Tick; the session's main thread takes them in
batches, server/live/session.py) and ends the trial itself: at the first tick
of success, or when the trial's simulated time reaches its time limit. After
the end the arm holds where it is and input is ignored.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from typing import Any

import numpy as np

from controllers import MODES, ControlSettings, JoystickSample, make_system
from scenes import make_scene
from server.live.client_report import ClientHealth, ClientReport
from server.live.input_latch import InputLatch
from server.live.session import TrialSpec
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
HOLD = JoystickSample(present=False)
"""The sample a trial's arm gets after the trial's end: nobody at the stick, so it holds."""


class TrialRecording:
    """The ticks of a study trial not yet taken, and how the trial ended. The control
    thread adds; the session's main thread takes. Thread-safe."""

    def __init__(self, spec: TrialSpec, start: Tick) -> None:
        """``start``: the trial's start (tick 0); the trial's clock starts with the loop."""
        self.spec = spec
        self._lock = threading.Lock()
        self._pending: list[tuple[int, Tick]] = [(0, start)]
        self._first_s: float | None = None  # when the first pending tick ran [s, monotonic]
        self.ticks = 1
        """Ticks recorded so far, the start included."""
        self.outcome: str | None = None
        """"success" or "timeout" once the trial is over (None while it runs)."""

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
            limit = self.spec.time_limit_s
            if tick.task.success:
                self.outcome = "success"
            elif limit is not None and tick.t >= limit - TIME_LIMIT_EPS_S:
                self.outcome = "timeout"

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
        self._instruction = self.teleop.scene.instruction
        self.trial = 1
        """The trial's number in this session: 1, then one more at each reset."""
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

    def start(self) -> None:
        self._thread.start()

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
        """What the page says about itself, arrived at ``arrival_s`` [s, monotonic]."""
        with self._client_lock:
            self._client.report(report, arrival_s)

    @property
    def latest(self) -> Tick:
        return self._latest

    def real_time_factor(self) -> float:
        """Simulated over wall time across the last second (1.0: real time)."""
        window = list(self._window)
        if len(window) < 2 or window[-1][0] <= window[0][0]:
            return 0.0
        (t0, n0), (t1, n1) = window[0], window[-1]
        return (n1 - n0) * self.teleop.control_dt_s / (t1 - t0)

    def state(self) -> dict[str, object]:
        """The latest tick as a `drive` record, plus the trial's instruction, what the
        system commands the gripper (0 open, 1 closed; ``gripper`` is the closure
        measured), the page's reports (ClientHealth) and the loop's health."""
        record = self._latest.as_record()
        now = time.monotonic()
        with self._client_lock:  # not the control lock: a tick holds that
            client = self._client.as_record()
        record |= {
            "scene": self.scene_name,
            "system": self.system_name,
            "trial": self.trial,
            "trial_over": self.recording is not None and self.recording.over,
            "outcome": self.recording.outcome if self.recording is not None else None,
            "time_limit_s": self.recording.spec.time_limit_s if self.recording is not None else None,
            "instruction": self._instruction,
            "client": client,
            "real_time_factor": round(self.real_time_factor(), 4),
            "input_stale": self.latch.stale(now),
            "slips": self.slips,
            "tick_cost_ms": _percentiles_ms(self.tick_costs_s),
            "input_to_view_ms": _percentiles_ms(self.viewer.latencies_s) if self.viewer else None,
        }
        return record

    def _run(self) -> None:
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
            self._tick(now)
            due += 1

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
            if self.viewer is not None and self.viewer.wants_frame(now):
                overlays = self.teleop.status.overlays
                self.viewer.offer(frame_of(self.teleop.scene.data, overlays, changed_at), now)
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
