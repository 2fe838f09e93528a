"""Demonstrations: a task policy's commands carried out on the simulated arm.

The demonstrator is the other side of the policy's seam
(:mod:`controllers.policies.policy`): each control tick it observes the
scene, asks the policy for a task-space command, turns it into joint
velocities by differential IK on the pinch Jacobian (as the control systems
do theirs) and sends them through the robot's velocity interface, with the
physics stepped in between. It stops on the task's own success test or at
the time limit, and records every tick.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from controllers.diff_ik import DifferentialIK
from controllers.kinematics import Kinematics
from controllers.policies.banana import BananaPolicy
from controllers.policies.cabinet import CabinetPolicy
from controllers.policies.cereal import CerealPolicy
from controllers.policies.errors import UnknownTaskError
from controllers.policies.placement import randomise_placement
from controllers.policies.policy import CONTROL_DT_S, Observation, PhasedPolicy
from controllers.settings import ControlSettings
from scenes import Scene, make_scene
from scenes.robot import HOME_Q_RAD

TASK_POLICIES: dict[str, Callable[[], PhasedPolicy]] = {
    "banana": BananaPolicy,
    "cereal": CerealPolicy,
    "cabinet": CabinetPolicy,
}
"""The user study's three tasks and a maker of each one's scripted policy."""
TIME_LIMIT_S: dict[str, float] = {"banana": 45.0, "cereal": 50.0, "cabinet": 40.0}
"""Simulated time a demonstration may take [s]: three to four times the longest successful
run measured (benchmarks/demonstrations.py, docs/demonstrations.md)."""


@dataclass(frozen=True)
class Demonstration:
    """One run of a task policy, one row per control tick (100 Hz), base frame.

    Row k holds the state the tick's command was made from (``t``, ``q``) and that
    command: the joints' (``qd``), the gripper's, and the task-space command the
    joints' were made from (``pinch_velocity``, ``angular_velocity``, ``phase``).
    """

    task: str
    seed: int
    t: np.ndarray  # (n,) [s] since the start
    q: np.ndarray  # (n, 7) measured joint positions [rad]
    qd: np.ndarray  # (n, 7) the joint-velocity command sent [rad/s]
    gripper: np.ndarray  # (n,) gripper command: 0 open, 1 closed
    pinch_velocity: np.ndarray  # (n, 3) the policy's pinch velocity [m/s]
    angular_velocity: np.ndarray  # (n, 3) the policy's tool angular velocity [rad/s]
    phase: tuple[str, ...]  # (n,) the policy's step at each tick
    success: bool
    """The task's own success test held after the last tick."""
    duration_s: float
    """Simulated time from the start to the end (success or the time limit) [s]."""


def demonstrate(task: str, seed: int, settings: ControlSettings | None = None) -> Demonstration:
    """Run ``task``'s scripted policy from the start drawn from ``seed``: the scene's reset
    (the paper's start noise), the props' placement drawn from the same seed, then
    control ticks with physics until the task's success test holds or its time limit."""
    if task not in TASK_POLICIES:
        raise UnknownTaskError(task, tuple(TASK_POLICIES))
    settings = settings or ControlSettings()
    scene = make_scene(task)
    scene.reset(seed)
    randomise_placement(scene, seed)
    policy = TASK_POLICIES[task]()
    policy.reset(scene)
    return _run(scene, policy, seed, settings)


def _run(scene: Scene, policy: PhasedPolicy, seed: int, settings: ControlSettings) -> Demonstration:
    kinematics = Kinematics()
    ik = DifferentialIK(kinematics.lower_rad, kinematics.upper_rad, settings)
    ik.set_posture(HOME_Q_RAD)
    substeps = round(CONTROL_DT_S / scene.dt)
    ticks = round(TIME_LIMIT_S[scene.name] / CONTROL_DT_S)
    t, q, qd, gripper = np.zeros(ticks), np.zeros((ticks, 7)), np.zeros((ticks, 7)), np.zeros(ticks)
    velocity, omega = np.zeros((ticks, 3)), np.zeros((ticks, 3))
    phases: list[str] = []
    twist = np.empty(6)
    success = False
    n = 0
    while n < ticks and not success:
        observation = Observation.of(scene)
        command = policy.command(observation)
        q_now = scene.arm_q
        kinematics.update(q_now)
        twist[:3], twist[3:] = command.pinch_velocity, command.angular_velocity
        qd_command, _ = ik.solve(q_now, kinematics.jacobian("pinch"), twist, CONTROL_DT_S)
        scene.apply_joint_velocity(qd_command, CONTROL_DT_S)
        scene.set_gripper(command.gripper)
        scene.step(substeps)
        t[n], q[n], qd[n], gripper[n] = observation.t_s, q_now, qd_command, command.gripper
        velocity[n], omega[n] = command.pinch_velocity, command.angular_velocity
        phases.append(command.phase)
        success = scene.observe().success
        n += 1
    return Demonstration(
        task=scene.name,
        seed=seed,
        t=t[:n],
        q=q[:n],
        qd=qd[:n],
        gripper=gripper[:n],
        pinch_velocity=velocity[:n],
        angular_velocity=omega[:n],
        phase=tuple(phases),
        success=success,
        duration_s=float(scene.data.time),
    )
