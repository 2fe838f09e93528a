"""A task scene compiled with the robot: MuJoCo model, data and the task's rules."""

from __future__ import annotations

import mujoco
import numpy as np

from scenes.body_words import geom_words
from scenes.contacts import body_mask, pressed_hardest
from scenes.robot import ASSETS_DIR, FINGER_BODIES, FINGER_TRAVEL_M, HOME_Q_RAD, RobotIndex
from scenes.task import Task, TaskStatus

START_Q_RAD = HOME_Q_RAD
"""The shared start pose: Kinova's home, arm raised in front of the user,
gripper pointing forward and level, clear of every prop in every scene."""

HOLD_LEAD_RAD = 0.003
"""How far a joint's target may stay ahead of the joint against the command (what
holding a load the gravity compensation does not carry takes: a 0.4 kg box at
0.7 m needs 1.4 mrad on joint 2); more was wound up against an obstacle."""

HELD_BACK_LEAD = 0.5
"""A joint whose target leads it by more than this fraction of the most its servo can
push (forcerange / kp: where the servo's torque saturates), the way the command goes,
is held back by something. Measured with the four systems in three scenes: in free
motion within the workspace the lead stays at about 1 % of that (10 % at full reach);
pressed down on the apple or the table it passes 50 % 0.3-0.4 s after the first
contact."""

SETTLE_S = 0.3
"""Physics time run at reset with the arm held still, so that props (and the
cereal particles) are at rest when a trial starts; the clock then restarts at 0."""


class Scene:
    """One task scene: the compiled world and the task that judges it.

    The arm is driven through joint-position targets (the robot's low-level
    servo); :meth:`set_arm_targets` clamps them to the joint ranges.
    """

    def __init__(self, task: Task) -> None:
        self.task = task
        spec = mujoco.MjSpec.from_file(str(ASSETS_DIR / task.xml_file))
        task.build(spec)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.robot = RobotIndex.from_model(self.model)
        task.bind(self.model, self.robot)
        ctrl_range = self.model.actuator_ctrlrange[self.robot.arm_actuators]
        limited = self.model.actuator_ctrllimited[self.robot.arm_actuators].astype(bool)
        self._target_low = np.where(limited, ctrl_range[:, 0], -np.inf)  # (7,) [rad]
        self._target_high = np.where(limited, ctrl_range[:, 1], np.inf)
        bias = self.model.actuator_biasprm[self.robot.arm_actuators]
        self._kp = -bias[:, 1]  # (7,) [N m / rad]
        self._servo_lag_s = bias[:, 2] / bias[:, 1]  # kv / kp [s]
        self._damping_s = self.model.dof_damping[self.robot.arm_dof] / self._kp  # (7,) [s]
        self._accel_nv = np.zeros(self.model.nv)  # (nv,) buffers for mj_mulM
        self._torque_nv = np.zeros(self.model.nv)
        # (7,) [rad] the lead of a target over its joint at which the servo's torque
        # saturates: any further lead of a blocked joint is wind-up, no more force
        self._max_lead_rad = self.model.actuator_forcerange[self.robot.arm_actuators, 1] / self._kp
        self._q_target = np.zeros(7)
        self._qd_target = np.zeros(7)
        self._robot_mask = body_mask(self.model, self.robot.bodies)
        self._fingers = frozenset(self.model.body(name).id for name in FINGER_BODIES)
        self.reset(seed=0)

    @property
    def name(self) -> str:
        return self.task.name

    @property
    def instruction(self) -> str:
        """What the participant is asked to do in the current trial, with its target."""
        return self.task.trial_instruction()

    @property
    def gripper_start_command(self) -> float:
        """The gripper command a trial starts with: closed (1) if the task starts with
        something in the gripper, else open (0)."""
        return 1.0 if self.task.gripper_start > 0.0 else 0.0

    @property
    def dt(self) -> float:
        """Physics timestep in [s]."""
        return float(self.model.opt.timestep)

    def reset(self, seed: int | None = None, noise: bool = True) -> np.ndarray:
        """Start a new trial: start pose (+ the task's noise) and props; returns q (7,) [rad].

        The same seed always gives the same start state.
        """
        rng = np.random.default_rng(seed)
        model, data, robot = self.model, self.data, self.robot
        mujoco.mj_resetData(model, data)
        q_start = START_Q_RAD + (self.task.start_noise.sample(rng) if noise else 0.0)
        data.qpos[robot.arm_qpos] = q_start
        self.set_arm_targets(q_start)
        self.set_gripper(self.gripper_start_command)
        data.qpos[robot.finger_qpos] = self.task.gripper_start * FINGER_TRAVEL_M
        self.task.reset(model, data, rng)
        mujoco.mj_forward(model, data)
        self.step(round(SETTLE_S / self.dt))
        data.time = 0.0
        return q_start

    def place_arm(self, q_rad: np.ndarray) -> None:
        """Put the arm at rest at ``q_rad`` (7,) with its servo targets there (props stay)."""
        self.data.qpos[self.robot.arm_qpos] = q_rad
        self.data.qvel[self.robot.arm_dof] = 0.0
        self.set_arm_targets(q_rad)
        mujoco.mj_forward(self.model, self.data)

    def step(self, n: int = 1) -> None:
        """Advance the physics by ``n`` timesteps.

        mj_step leaves body and site poses at the positions before its last
        integration; recomputing the kinematics makes them match qpos (the
        contacts stay those of the last step, 2 ms old).
        """
        mujoco.mj_step(self.model, self.data, nstep=n)
        mujoco.mj_kinematics(self.model, self.data)

    def set_arm_targets(self, q_target_rad: np.ndarray) -> None:
        """Set the servo targets of joints 1-7 (7,) [rad], clamped to the joint ranges."""
        self._q_target = np.clip(q_target_rad, self._target_low, self._target_high)
        self._qd_target = np.zeros(7)
        self.data.ctrl[self.robot.arm_actuators] = self._q_target

    def apply_joint_velocity(self, qd_rad_s: np.ndarray, dt: float) -> None:
        """The robot's velocity interface: a joint-velocity command (7,) [rad/s] for the
        next ``dt`` [s], reached at a constant acceleration over that time.

        As a drive does, the servo is fed forward what the motion takes: the
        target at mid-tick, the velocity (so a moving target is not lagged by
        kv/kp x speed) and the torque of the acceleration through the arm's
        inertia and of the joints' damping (so starting and stopping do not
        leave the servo behind, to catch up past the command afterwards).
        """
        q = self.data.qpos[self.robot.arm_qpos]
        # A joint held back (by contact) lets its target lead it by no more than the
        # servo's torque needs, and a command turning away lets go of that lead at
        # once: the way out of a contact starts at the command's speed.
        lead = self._q_target - q
        hold = np.where(lead * qd_rad_s < 0.0, HOLD_LEAD_RAD, self._max_lead_rad)
        start, before = q + np.clip(lead, -hold, hold), self._qd_target
        accel = (qd_rad_s - before) / dt
        mid_velocity = 0.5 * (before + qd_rad_s)
        # the torque of that acceleration through the joint-space inertia (the arm's
        # rows of M times the arm's accelerations: nothing else is commanded)
        self._accel_nv[self.robot.arm_dof] = accel
        mujoco.mj_mulM(self.model, self.data, self._torque_nv, self._accel_nv)
        torque = self._torque_nv[self.robot.arm_dof]
        mid = start + (0.5 * dt) * (before + 0.25 * dt * accel)
        ctrl = mid + (self._servo_lag_s + self._damping_s) * mid_velocity + torque / self._kp
        target = np.clip(start + mid_velocity * dt, q - self._max_lead_rad, q + self._max_lead_rad)
        self._q_target = np.clip(target, self._target_low, self._target_high)
        self._qd_target = np.array(qd_rad_s, dtype=float)
        self.data.ctrl[self.robot.arm_actuators] = np.clip(ctrl, self._target_low, self._target_high)

    def set_gripper(self, closed_fraction: float) -> None:
        """Gripper command: 0 fully open ... 1 fully closed."""
        self.data.ctrl[self.robot.gripper_actuator] = float(np.clip(closed_fraction, 0.0, 1.0))

    @property
    def arm_q(self) -> np.ndarray:
        """Joint positions of joints 1-7 (7,) [rad]."""
        return self.data.qpos[self.robot.arm_qpos].copy()

    @property
    def arm_qd(self) -> np.ndarray:
        """Joint velocities of joints 1-7 (7,) [rad/s]."""
        return self.data.qvel[self.robot.arm_dof].copy()

    @property
    def gripper_closed_fraction(self) -> float:
        """Measured finger closure: 0 open ... 1 closed."""
        return float(self.data.ten_length[self.robot.grip_tendon] / FINGER_TRAVEL_M)

    def site_pos(self, site: int) -> np.ndarray:
        """Position (3,) of a site in the base frame [m]."""
        return self.data.site_xpos[site].copy()

    def site_rot(self, site: int) -> np.ndarray:
        """Rotation matrix (3, 3) of a site in the base frame; columns are its axes."""
        return self.data.site_xmat[site].reshape(3, 3).copy()

    def site_quat(self, site: int) -> np.ndarray:
        """Orientation of a site as a unit quaternion (4,) wxyz, base frame."""
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, self.data.site_xmat[site])
        return quat

    def held_back_by(self) -> str | None:
        """What the arm is pressing on, in words ("the table"), while the command drives a
        joint that is held back (its servo's target far ahead of it, the way the command
        goes: :data:`HELD_BACK_LEAD`); None while the arm moves as commanded, once the
        command no longer pushes (a stick let go), or when it touches nothing."""
        lead = self._q_target - self.data.qpos[self.robot.arm_qpos]
        pushed = (np.abs(lead) > HELD_BACK_LEAD * self._max_lead_rad) & (lead * self._qd_target > 0.0)
        if not pushed.any():
            return None
        geom = pressed_hardest(self.model, self.data, self._robot_mask, self._fingers)
        return None if geom is None else geom_words(self.model, geom)

    def observe(self) -> TaskStatus:
        """The task's status now; call once per control tick."""
        return self.task.observe(self.model, self.data)
