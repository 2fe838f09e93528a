"""The contract of a task scene: props, a seeded start, a success test, progress.

A :class:`Task` owns what makes one scene a task: the MJCF file of its props,
any props built in code, how the start pose is perturbed, and how to tell from
the simulation state that the participant is done. :class:`scenes.scene.Scene`
composes a task with the robot and the physics.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import ClassVar

import mujoco
import numpy as np

from scenes.robot import RobotIndex

ANY_ANGLE_RAD = np.pi
"""Half-width of "any angle" noise: uniform over a whole turn."""
STUDY_NOISE_RAD = np.deg2rad(20.0)
"""The paper's user-study noise on joints 5 and 6: uniform within +-20 degrees."""


@dataclass(frozen=True)
class StartNoise:
    """Uniform noise on the start pose: half-width per arm joint, in [rad]."""

    half_width_rad: tuple[float, float, float, float, float, float, float]

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """One draw of joint offsets, shape (7,), in [rad]."""
        half = np.asarray(self.half_width_rad)
        return rng.uniform(-half, half)


USER_STUDY_NOISE = StartNoise((0.0, 0.0, 0.0, 0.0, STUDY_NOISE_RAD, STUDY_NOISE_RAD, ANY_ANGLE_RAD))
"""User study: +-20 deg on joints 5 and 6, any angle on joint 7 (paper, Study Protocol)."""
ROTATION_STUDY_NOISE = StartNoise((0.0, 0.0, 0.0, 0.0, 0.0, 0.0, ANY_ANGLE_RAD))
"""Rotation study: noise on joint 7 only (paper, Rotation Control Study)."""
TRANSLATION_STUDY_NOISE = StartNoise((0.0, 0.0, 0.0, 0.0, STUDY_NOISE_RAD, 0.0, ANY_ANGLE_RAD))
"""Translation study: noise on joints 5 and 7 (paper, Translation Control Study)."""

Progress = dict[str, float | int | bool | str]


@dataclass(frozen=True)
class TaskStatus:
    """What a task says about the current state: done or not, and its progress figures."""

    success: bool
    progress: Progress = field(default_factory=dict)


class Task(ABC):
    """One task scene. Subclasses set the class attributes and implement :meth:`observe`.

    Lifecycle: :meth:`build` edits the spec before compilation, :meth:`bind`
    looks up ids in the compiled model, :meth:`reset` places the props for a
    new trial, and :meth:`observe` is called once per control tick.
    """

    name: ClassVar[str]
    instruction: ClassVar[str]
    """What the participant is asked to do, in one sentence."""
    xml_file: ClassVar[str]
    """The scene's MJCF file in ``scenes/assets`` (it includes the kitchen and the robot)."""
    start_noise: ClassVar[StartNoise] = USER_STUDY_NOISE
    gripper_start: ClassVar[float] = 0.0
    """Finger closure at the start: 0 open ... 1 closed. Above 0 the trial starts
    with the gripper closed on something (the rotation task's laser pointer)."""

    def build(self, spec: mujoco.MjSpec) -> None:  # noqa: B027 - optional hook
        """Add props that are easier to make in code than in MJCF (default: none)."""

    def bind(self, model: mujoco.MjModel, robot: RobotIndex) -> None:
        """Look up the ids :meth:`observe` needs in the compiled model."""
        self.robot = robot

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> None:  # noqa: B027
        """Place the props for a new trial and forget the last trial's history."""

    @abstractmethod
    def observe(self, model: mujoco.MjModel, data: mujoco.MjData) -> TaskStatus:
        """The task's status in the current state. Called once per control tick,
        so tasks whose success needs history (a dwell, a crossing) keep it here."""

    def trial_instruction(self) -> str:
        """The instruction for the current trial, naming its target where it has one
        (default: the task's one instruction)."""
        return self.instruction

    def options(self) -> dict[str, str]:
        """The trial options in force (a target, a goalpost position), for the record."""
        return {}
