"""The seam between a task policy and whatever carries its commands out.

A policy observes the scene (the props' poses in the MuJoCo data, read
through the scene; the measured pinch pose) and returns, every control tick,
a :class:`TaskCommand`: the pinch's linear velocity, the tool's angular
velocity and the gripper. It never touches joints. The demonstrator
(:mod:`controllers.policies.demonstrator`) turns the command into joint
velocities by differential IK; a simulated participant may turn the same
command into joystick samples for any control system instead.

A :class:`PhasedPolicy` is a list of :class:`Step` s (approach, descend,
grasp, lift, ...), each a target pose recomputed every tick from what is
observed, servoed toward in a straight line within the control systems'
speed caps.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np
import pinocchio as pin

from controllers.errors import InvalidInputError
from controllers.settings import ControlSettings
from scenes import Scene

CONTROL_DT_S = 0.01
"""The control tick [s]: 100 Hz, as the live server runs."""
SPEED_FRACTION = 0.9
"""A policy moves at up to 90 % of the control systems' caps: the margin keeps
the pinch under the cap when the servo's lag lets it run a little ahead."""
POSITION_GAIN_PER_S = 5.0
"""Pinch velocity [m/s] per metre of position error below saturation: a step
settles to 2 mm in about 0.5 s, well inside the servo's bandwidth."""
ORIENTATION_GAIN_PER_S = 5.0
"""Angular velocity [rad/s] per radian of orientation error below saturation."""


class Pose(NamedTuple):
    """A pinch pose: position (3,) [m] and rotation (3, 3), base frame."""

    pos: np.ndarray
    rot: np.ndarray


class Observation(NamedTuple):
    """What a policy sees at one control tick. The pinch pose is measured (MuJoCo's
    site at the measured joints); the scene is for reading the props' poses."""

    t_s: float
    pinch: Pose
    scene: Scene

    @classmethod
    def of(cls, scene: Scene) -> Observation:
        site = scene.robot.pinch_site
        return cls(float(scene.data.time), Pose(scene.site_pos(site), scene.site_rot(site)), scene)


class TaskCommand(NamedTuple):
    """A policy's command for one tick, in the base frame."""

    pinch_velocity: np.ndarray  # (3,) [m/s]
    angular_velocity: np.ndarray  # (3,) [rad/s] of the tool, about the pinch
    gripper: float  # 0 open, 1 closed
    phase: str  # the step the policy is in
    target: Pose | None = None
    """The pose the step servoes toward (None once the policy is done): a simulated
    participant aims at it, where a system under position control needs a pose."""


Target = Callable[[Observation], Pose]


@dataclass(frozen=True)
class Step:
    """One phase of a policy: servo toward ``target`` (recomputed every tick) with the
    gripper commanded ``gripper``. Done once the pose is within the tolerances and
    ``dwell_s`` [s] have passed since the step began."""

    name: str
    target: Target
    gripper: float
    tolerance_m: float = 0.003
    tolerance_rad: float = np.deg2rad(2.0)
    dwell_s: float = 0.0
    on_done: Callable[[Observation], None] | None = None
    """Called once the step is done: freeze what later steps need (a grasp offset)."""


def body_pose(scene: Scene, body: int) -> Pose:
    """Where a body (its id) is now: origin (3,) [m] and rotation (3, 3), base frame."""
    data = scene.data
    return Pose(data.xpos[body].copy(), data.xmat[body].reshape(3, 3).copy())


def pose_error(target: Pose, current: Pose) -> tuple[np.ndarray, np.ndarray]:
    """Position error (3,) [m] and rotation error as a vector (3,) [rad] (axis times
    angle, base frame) that take ``current`` to ``target``."""
    return target.pos - current.pos, np.asarray(pin.log3(target.rot @ current.rot.T))


class PhasedPolicy(ABC):
    """A task's scripted expert: its steps in order, then holding still."""

    task: ClassVar[str]

    def __init__(self, settings: ControlSettings | None = None, control_dt_s: float = CONTROL_DT_S) -> None:
        self.settings = settings or ControlSettings()
        self.control_dt_s = control_dt_s
        self.linear_speed_m_s = SPEED_FRACTION * self.settings.linear_speed_m_s
        self.angular_speed_rad_s = SPEED_FRACTION * self.settings.angular_speed_rad_s
        self._steps: list[Step] = []
        self._index = 0
        self._step_start_s = 0.0
        self._velocity, self._omega = np.zeros(3), np.zeros(3)
        self._frozen_pose: Pose | None = None

    def reset(self, scene: Scene) -> None:
        """Plan the steps for this trial's scene, as it is after its reset."""
        task = scene.task
        if task.name != self.task:
            raise InvalidInputError(f"the {self.task} policy runs the {self.task} scene, not {task.name!r}")
        self._steps = self._plan(scene)
        self._index = 0
        self._step_start_s = float(scene.data.time)
        self._velocity, self._omega = np.zeros(3), np.zeros(3)
        self._frozen_pose = None

    @property
    def phases(self) -> tuple[str, ...]:
        """The steps' names, in order (a command's phase is one of them, or "done")."""
        return tuple(step.name for step in self._steps)

    def command(self, observation: Observation) -> TaskCommand:
        """This tick's command from what is observed (advancing a step that is done)."""
        if self._index >= len(self._steps):
            return self._ramped(np.zeros(3), np.zeros(3), self._last_gripper(), "done", None)
        step = self._steps[self._index]
        target = step.target(observation)
        position_error, rotation_error = pose_error(target, observation.pinch)
        reached = (
            float(np.linalg.norm(position_error)) <= step.tolerance_m
            and float(np.linalg.norm(rotation_error)) <= step.tolerance_rad
        )
        dwelt = observation.t_s - self._step_start_s >= step.dwell_s
        if reached and dwelt:
            if step.on_done is not None:
                step.on_done(observation)
            self._index += 1
            self._step_start_s = observation.t_s
        velocity, omega = self._servo(position_error, rotation_error)
        return self._ramped(velocity, omega, step.gripper, step.name, target)

    @abstractmethod
    def _plan(self, scene: Scene) -> list[Step]:
        """The task's steps for this trial."""

    def _servo(self, position_error: np.ndarray, rotation_error: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Proportional toward the target, scaled uniformly under the caps (a straight
        path: the pinch and the turn arrive together)."""
        velocity = POSITION_GAIN_PER_S * position_error
        omega = ORIENTATION_GAIN_PER_S * rotation_error
        return self._capped(velocity, omega)

    def _capped(self, velocity: np.ndarray, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        ratio = max(
            1.0,
            float(np.linalg.norm(velocity)) / self.linear_speed_m_s,
            float(np.linalg.norm(omega)) / self.angular_speed_rad_s,
        )
        return velocity / ratio, omega / ratio

    def _ramped(
        self, velocity: np.ndarray, omega: np.ndarray, gripper: float, phase: str, target: Pose | None
    ) -> TaskCommand:
        """The command, its change per tick limited to the control systems' accelerations
        (their ramp: full speed in 0.1 s), so a new step does not kick the arm."""
        dt = self.control_dt_s
        dv, dw = velocity - self._velocity, omega - self._omega
        excess = max(
            1.0,
            float(np.linalg.norm(dv)) / (self.settings.linear_accel_m_s2 * dt),
            float(np.linalg.norm(dw)) / (self.settings.angular_accel_rad_s2 * dt),
        )
        self._velocity, self._omega = self._velocity + dv / excess, self._omega + dw / excess
        return TaskCommand(self._velocity.copy(), self._omega.copy(), gripper, phase, target)

    def _freeze(self, observation: Observation) -> None:
        """Keep the pinch pose as it is now (a step's ``on_done``), for :meth:`_frozen`."""
        self._frozen_pose = observation.pinch

    def _frozen(self, observation: Observation) -> Pose:
        """The pinch pose kept by the last :meth:`_freeze`: held still while the fingers
        close or open, and the start of moves made from there."""
        return self._frozen_pose or observation.pinch

    def _last_gripper(self) -> float:
        return self._steps[-1].gripper if self._steps else 0.0
