"""Teleoperation: a control system driving a scene's arm, tick by tick, with physics.

The one loop that both `pointandgo drive` (as fast as it can) and the live
server (in real time) run: read the arm's state, ask the control system for
a command, apply it, step the physics, ask the task how it is going.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers import NEUTRAL, ControlSystem, JoystickSample
from controllers.frames import frame2_axes, horizontal_direction
from scenes import Scene, TaskStatus

CONTROL_DT_S = 0.01
"""100 Hz control, the default (the paper's arm and this project: >= 60 Hz)."""


@dataclass(frozen=True)
class Tick:
    """The state after one control tick. Positions in the base frame [m]."""

    t: float
    mode: str
    mode_switches: int
    q: np.ndarray  # (7,) [rad]
    qd: np.ndarray  # (7,) [rad/s]
    pinch_pos: np.ndarray
    pinch_quat: np.ndarray  # (4,) wxyz; its z axis is the pointing axis z1
    flange_pos: np.ndarray
    wrist_center: np.ndarray
    x2: np.ndarray
    z3: np.ndarray | None
    gripper: float  # measured closure, 0 open ... 1 closed
    gripper_command: float  # what the system commands: 0 open, 1 closed
    task: TaskStatus
    joystick: JoystickSample = NEUTRAL
    """The sample this tick's command was made from (neutral for a trial's start)."""
    waits_for_neutral: bool = False
    """The mode ignores the stick until it has been back at neutral once (after a mode
    switch: controllers/stick_after_switch.py). Not in :meth:`as_record`: the log
    holds the samples and the mode switches it follows from."""
    held_back_by: str | None = None
    """What the arm is pressing on, in words, while it is held back (the command drives
    a joint its servo cannot move: :meth:`scenes.Scene.held_back_by`); None while it
    moves as asked or nothing drives it. For the participant's HUD, who cannot feel it;
    not in :meth:`as_record` either."""

    def as_record(self) -> dict[str, object]:
        """The tick as plain data (the fields of a `pointandgo drive` line)."""

        def vector(value: np.ndarray | None) -> list[float] | None:
            return None if value is None else [float(v) for v in value]

        return {
            "t": round(self.t, 6),
            "mode": self.mode,
            "mode_switches": self.mode_switches,
            "q": vector(self.q),
            "qd": vector(self.qd),
            "pinch_pos": vector(self.pinch_pos),
            "pinch_quat": vector(self.pinch_quat),
            "flange_pos": vector(self.flange_pos),
            "wrist_center": vector(self.wrist_center),
            "x2": vector(self.x2),
            "z3": vector(self.z3),
            "gripper": self.gripper,
            "gripper_command": self.gripper_command,
            "axes": [self.joystick.x, self.joystick.y, self.joystick.twist],
            "buttons": sorted(self.joystick.buttons),
            "present": self.joystick.present,
            "success": self.task.success,
            "progress": self.task.progress,
        }


class Teleoperation:
    """A scene and a control system, stepped together."""

    def __init__(self, scene: Scene, system: ControlSystem, control_dt_s: float = CONTROL_DT_S) -> None:
        substeps = control_dt_s / scene.dt
        if abs(substeps - round(substeps)) > 1e-9 or round(substeps) < 1:
            raise ValueError(
                f"control_dt_s {control_dt_s} must be a multiple of the {scene.dt} s physics step"
            )
        self.scene = scene
        self.system = system
        self.control_dt_s = control_dt_s
        self.substeps = round(substeps)

    def reset(self, seed: int | None = None, noise: bool = True) -> Tick:
        """A new trial: the scene's start pose (with its noise unless told not) and a fresh system."""
        q_start = self.scene.reset(seed=seed, noise=noise)
        self.system.reset(q_start, gripper=self.scene.gripper_start_command)
        self.status = self.system.status()
        """The control system's status after the last tick (its overlays, frames)."""
        return self.snapshot(self.scene.observe())

    def tick(self, joystick: JoystickSample) -> Tick:
        """One control tick: command from the current state, then the physics for ``control_dt_s``."""
        scene = self.scene
        command = self.system.step(scene.arm_q, scene.arm_qd, joystick, self.control_dt_s)
        self.status = command.status
        scene.apply_joint_velocity(command.qd_rad_s, self.control_dt_s)
        scene.set_gripper(command.gripper)
        scene.step(self.substeps)
        return self.snapshot(scene.observe(), joystick)

    def snapshot(self, task: TaskStatus, joystick: JoystickSample = NEUTRAL) -> Tick:
        scene, robot = self.scene, self.scene.robot
        rot = scene.site_rot(robot.pinch_site)
        x2, _ = frame2_axes(rot, self.system.theta_align_rad)
        return Tick(
            t=float(scene.data.time),
            mode=self.system.mode,
            mode_switches=self.system.mode_switches,
            q=scene.arm_q,
            qd=scene.arm_qd,
            pinch_pos=scene.site_pos(robot.pinch_site),
            pinch_quat=scene.site_quat(robot.pinch_site),
            flange_pos=scene.site_pos(robot.flange_site),
            wrist_center=scene.site_pos(robot.wrist_center_site),
            x2=x2,
            z3=horizontal_direction(rot[:, 2], self.system.settings.vertical_cos),
            gripper=scene.gripper_closed_fraction,
            gripper_command=self.system.gripper,
            task=task,
            joystick=joystick,
            waits_for_neutral=self.status.waits_for_neutral,
            held_back_by=scene.held_back_by(),
        )
