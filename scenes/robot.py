"""The Kinova Gen3 arm and gripper: file, names and poses shared by all scenes.

All positions are in the robot base frame, which is also the MuJoCo world
frame of every scene: z up, x forward (the way the seated user faces), y to
the user's left.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

ASSETS_DIR = Path(__file__).parent / "assets"
ROBOT_XML = ASSETS_DIR / "gen3.xml"
"""The one MJCF file of the robot: every scene includes it, pinocchio parses it."""

ARM_JOINTS = tuple(f"joint_{i}" for i in range(1, 8))
FINGER_JOINTS = ("finger_left", "finger_right")
GRIPPER_ACTUATOR = "gripper"
GRIPPER_TENDON = "grip"
FLANGE_SITE = "flange"
PINCH_SITE = "pinch"
WRIST_CENTER_SITE = "wrist_center"

FINGER_TRAVEL_M = 0.0425
"""Each finger's travel from open to closed (half of the 85 mm opening)."""

HOME_Q_DEG = (0.0, 15.0, 180.0, -130.0, 0.0, 55.0, 90.0)
"""Kinova's home pose: arm raised, flange z pointing forward (reference table)."""
HOME_Q_RAD = np.deg2rad(HOME_Q_DEG)

JOINT_SPEED_LIMIT_RAD_S = np.array([1.39, 1.39, 1.39, 1.39, 1.22, 1.22, 1.22])
"""Kinova Gen3 datasheet joint speed limits (joints 1-4, 5-7)."""

ROBOT_BODIES_ROOT = "gen3_mount"
FINGER_BODIES = ("finger_left", "finger_right")
GRIPPER_BODIES = ("gripper_base", *FINGER_BODIES)


@dataclass(frozen=True)
class RobotIndex:
    """Addresses of the robot's joints, actuators and sites in a compiled scene."""

    arm_qpos: np.ndarray  # (7,) indices into qpos
    arm_dof: np.ndarray  # (7,) indices into qvel
    arm_actuators: np.ndarray  # (7,) actuator ids, same order as ARM_JOINTS
    finger_qpos: np.ndarray  # (2,)
    gripper_actuator: int
    grip_tendon: int
    flange_site: int
    pinch_site: int
    wrist_center_site: int
    bodies: frozenset[int]  # every body of the arm and gripper
    gripper_bodies: frozenset[int]

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> RobotIndex:
        def jnt(name: str) -> mujoco._structs._MjModelJointViews:
            return model.joint(name)

        root = model.body(ROBOT_BODIES_ROOT).id
        robot_bodies = frozenset(b for b in range(model.nbody) if _descends_from(model, b, root))
        return cls(
            arm_qpos=np.array([jnt(n).qposadr[0] for n in ARM_JOINTS]),
            arm_dof=np.array([jnt(n).dofadr[0] for n in ARM_JOINTS]),
            arm_actuators=np.array([model.actuator(n).id for n in ARM_JOINTS]),
            finger_qpos=np.array([jnt(n).qposadr[0] for n in FINGER_JOINTS]),
            gripper_actuator=model.actuator(GRIPPER_ACTUATOR).id,
            grip_tendon=model.tendon(GRIPPER_TENDON).id,
            flange_site=model.site(FLANGE_SITE).id,
            pinch_site=model.site(PINCH_SITE).id,
            wrist_center_site=model.site(WRIST_CENTER_SITE).id,
            bodies=robot_bodies,
            gripper_bodies=frozenset(model.body(n).id for n in GRIPPER_BODIES),
        )


def _descends_from(model: mujoco.MjModel, body: int, ancestor: int) -> bool:
    while body != 0:
        if body == ancestor:
            return True
        body = int(model.body_parentid[body])
    return False
