"""A session loop: one scene and one control system, stepped in real time.

Each live session runs one in a process of its own (server/live/session.py).
The control loop runs in its own thread at the control rate (physics in
2 ms steps in between). It keeps to the wall clock: when a tick runs late
the next ones run back to back until simulated time has caught up, and only
if it falls more than MAX_LAG_S behind (an overloaded machine) does it give
up the lost time, counted in ``slips``. Display frames, not physics, are
what a slow viewer loses.
"""

from __future__ import annotations

import threading
import time
from collections import deque

import numpy as np

from controllers import MODES, make_system
from scenes import make_scene
from server.live.client_report import ClientHealth, ClientReport
from server.live.input_latch import InputLatch
from server.live.viewer import SceneViewer, frame_of
from server.settings import Settings
from server.teleop import Teleoperation, Tick

MAX_LAG_S = 0.25
"""Behind the wall clock by more than this, the loop gives the time up."""
RATE_WINDOW_S = 1.0
"""The real-time factor is measured over the last second."""
TICK_COST_SAMPLES = 500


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
    ) -> None:
        """``viewer``: stream the scene through a viser server of its own (on loopback)."""
        self.scene_name, self.system_name = scene, system
        system_ = make_system(system, modes=modes)
        self.teleop = Teleoperation(make_scene(scene), system_, settings.control_dt_s)
        self.latch = InputLatch(settings.input_timeout_s)
        self._lock = threading.Lock()  # the teleoperation: ticks against resets
        self._stop = threading.Event()
        self._latest = self.teleop.reset(seed=seed)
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
        """A new trial in this session: the scene's start pose and a fresh control system."""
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
        with self._lock:
            tick = self.teleop.tick(sample)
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
