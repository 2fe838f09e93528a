"""A recorded trial run again tick by tick, keeping what each tick shows and what the log says.

The run is server/replay.py's: a fresh scene and control system reset with the
trial's seed and noise (tick 0), then one tick per logged record with that record's
joystick sample. Each tick keeps the scene's joint positions (``qpos``, float32:
0.1 µm at the arm's reach) and mocap poses, from which a display frame is rebuilt
at once (forward kinematics), the control system's overlays (where the trial's view
drew them: ``ReplaySpec.guides``), and the re-simulated
pinch position; beside them the log's own input, mode and pinch position, decoded
batch by batch and kept as arrays (not the records: a five-minute trial is 30 000
of them). A five-minute cereal trial (136 joint coordinates) keeps about 20 MB.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from controllers import Overlay
from scenes import make_scene
from server.replay import ReplaySpec, sample_of, spec_system
from server.teleop import Teleoperation, Tick
from study.ticklog import TickLogError, decode_batch


@dataclass(frozen=True)
class StoredBatch:
    """A stored tick batch as the playback's process gets it (a copy of a TickBatch row's
    ``seq``, ``first_tick``, ``n_ticks``, simulated ``t_last`` [s] and blob)."""

    seq: int
    first_tick: int
    n_ticks: int
    t_last: float
    data: bytes


def check_whole(batches: Sequence[StoredBatch]) -> None:
    """Refuse (TickLogError) batches that are not a whole log from tick 0: 0, 1, 2 ...,
    each beginning at the tick after the one before (study.ticklog.records_of's rule)."""
    if not batches:
        raise TickLogError("the trial has no stored log")
    ticks = 0
    for expected_seq, batch in enumerate(batches):
        if batch.seq != expected_seq or batch.first_tick != ticks:
            raise TickLogError(
                f"the log is not whole: batch {batch.seq} begins at tick {batch.first_tick}, where batch"
                f" {expected_seq} at tick {ticks} was due"
            )
        ticks += batch.n_ticks


@dataclass(frozen=True)
class Logged:
    """What the log says of one tick: the joystick sample (``axes`` [x, y, twist],
    ``buttons`` held, ``present``), the ``mode`` after it, the gripper's command and
    measured closure (0 open … 1 closed), and whether the task succeeded."""

    tick: int
    t_s: float
    axes: tuple[float, float, float]
    buttons: tuple[str, ...]
    present: bool
    mode: str
    gripper_command: float
    gripper: float
    success: bool

    def as_dict(self) -> dict[str, Any]:
        return {
            "tick": self.tick,
            "t_s": self.t_s,
            "axes": list(self.axes),
            "buttons": list(self.buttons),
            "present": self.present,
            "mode": self.mode,
            "gripper_command": self.gripper_command,
            "gripper": self.gripper,
            "success": self.success,
        }


class Resimulation:
    """The trial run again, one stored batch at a time (:meth:`advance`). One thread
    advances; others may read every tick below :attr:`done` (written before it grows)."""

    def __init__(self, spec: ReplaySpec, batches: Sequence[StoredBatch]) -> None:
        """Raises TickLogError for a log that is not whole, what the registries raise
        for a scene or system they do not know (SceneError, ControllerError), and
        SystemChangedError (a ControllerError) when the system is not the trial's."""
        batches = sorted(batches, key=lambda b: b.seq)
        check_whole(batches)
        self._batches = batches
        self.ticks = sum(batch.n_ticks for batch in batches)
        """Ticks in the log, its start (tick 0) included."""
        self.duration_s = float(batches[-1].t_last)
        """The simulated time of the log's last tick [s]."""
        system = spec_system(spec)
        self.teleop = Teleoperation(make_scene(spec.scene, **spec.scene_options), system, spec.control_dt_s)
        self._spec = spec
        model = self.model = self.teleop.scene.model
        n = self.ticks
        self.qpos = np.empty((n, model.nq), np.float32)
        self.mocap_pos = np.empty((n, model.nmocap, 3), np.float32)
        self.mocap_quat = np.empty((n, model.nmocap, 4), np.float32)
        self.pinch_pos = np.empty((n, 3))
        """The re-simulated pinch position of each tick, base frame [m]."""
        self.logged_pinch_pos = np.empty((n, 3))
        self.error_m = np.empty(n)
        """Distance between the re-simulated and the logged pinch position, per tick [m]."""
        self._overlays: dict[str, np.ndarray] = {}  # name -> (n, 6) origin and vector, NaN: not shown
        self._t = np.empty(n)
        self._axes = np.empty((n, 3))
        self._present = np.empty(n, bool)
        self._gripper = np.empty((n, 2), np.float32)  # command, measured
        self._success = np.empty(n, bool)
        self._buttons: list[tuple[str, ...]] = []
        self._modes: list[str] = []
        self._next_batch = 0
        self.done = 0
        """Ticks re-simulated so far (0 … ticks)."""
        self.max_error_m = 0.0
        """The largest pinch distance over the ticks done [m]."""

    @property
    def finished(self) -> bool:
        return self.done == self.ticks

    def advance(self) -> bool:
        """Re-simulate the next stored batch's ticks; False once every tick is done.
        Raises TickLogError for a batch that does not hold the ticks it names."""
        if self._next_batch == len(self._batches):
            return False
        batch = self._batches[self._next_batch]
        records = decode_batch(batch.data)
        if [r["tick"] for r in records] != list(range(batch.first_tick, batch.first_tick + batch.n_ticks)):
            raise TickLogError(f"batch {batch.seq} does not hold the ticks it names")
        for record in records:
            if record["tick"] == 0:
                tick = self.teleop.reset(seed=self._spec.seed, noise=self._spec.noise)
            else:
                tick = self.teleop.tick(sample_of(record))
            self._keep(record, tick)
        self._next_batch += 1
        return True

    def _keep(self, record: dict[str, Any], tick: Tick) -> None:
        k = self.done
        data = self.teleop.scene.data
        self.qpos[k] = data.qpos
        self.mocap_pos[k] = data.mocap_pos
        self.mocap_quat[k] = data.mocap_quat
        for overlay in self.teleop.status.overlays if self._spec.guides else ():
            track = self._overlays.get(overlay.name)
            if track is None:
                track = self._overlays[overlay.name] = np.full((self.ticks, 6), np.nan, np.float32)
            track[k, :3], track[k, 3:] = overlay.origin, overlay.vector
        self.pinch_pos[k] = tick.pinch_pos
        self.logged_pinch_pos[k] = record["pinch_pos"]
        self.error_m[k] = np.linalg.norm(self.pinch_pos[k] - self.logged_pinch_pos[k])
        self.max_error_m = max(self.max_error_m, float(self.error_m[k]))
        self._t[k] = record["t"]
        self._axes[k] = record["axes"]
        self._present[k] = record["present"]
        self._gripper[k] = record["gripper_command"], record["gripper"]
        self._success[k] = record["success"]
        self._buttons.append(tuple(record["buttons"]))
        self._modes.append(record["mode"])
        self.done = k + 1

    def logged(self, tick: int) -> Logged:
        """What the log says of ``tick`` (one of the ticks done)."""
        self._require_done(tick)
        x, y, twist = (float(v) for v in self._axes[tick])
        return Logged(
            tick=tick,
            t_s=float(self._t[tick]),
            axes=(x, y, twist),
            buttons=self._buttons[tick],
            present=bool(self._present[tick]),
            mode=self._modes[tick],
            gripper_command=float(self._gripper[tick, 0]),
            gripper=round(float(self._gripper[tick, 1]), 4),
            success=bool(self._success[tick]),
        )

    def show(self, tick: int, data: mujoco.MjData) -> tuple[Overlay, ...]:
        """Put ``data`` (of :attr:`model`, not the run's own) in the pose of ``tick``
        (one of the ticks done): body poses by forward kinematics; its overlays (none
        where the participant's view drew none)."""
        self._require_done(tick)
        data.qpos[:] = self.qpos[tick]
        data.mocap_pos[:] = self.mocap_pos[tick]
        data.mocap_quat[:] = self.mocap_quat[tick]
        mujoco.mj_kinematics(self.model, data)
        overlays = []
        for name, track in self._overlays.items():
            if not np.isnan(track[tick, 0]):
                values = track[tick].astype(float)
                overlays.append(Overlay(name, values[:3], values[3:]))
        return tuple(overlays)

    def _require_done(self, tick: int) -> None:
        if not 0 <= tick < self.done:
            raise IndexError(f"tick {tick} is not re-simulated yet: ticks 0 to {self.done - 1} are")
