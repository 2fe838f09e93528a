"""The contract every control system keeps, and the machinery they share.

A control system is reset with the robot's joint positions; on every control
tick it takes the joint positions and velocities, a joystick sample and dt,
and returns a joint-velocity command for joints 1-7, a gripper command and
its status. All vectors are in the robot base frame.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from typing import ClassVar, NamedTuple

import numpy as np

from controllers.diff_ik import DifferentialIK
from controllers.errors import InvalidInputError
from controllers.frames import frame2_axes, horizontal_direction
from controllers.joystick import JoystickSample
from controllers.kinematics import Kinematics
from controllers.reference import ToolReference
from controllers.settings import ControlSettings
from controllers.stick_after_switch import STICK_AFTER_SWITCH, WAITS_FOR_NEUTRAL, StickGate, stated_behaviour
from controllers.vec3 import cross, norm
from scenes.robot import HOME_Q_RAD

MODES = ("translation", "rotation")
MAX_DT_S = 0.1
"""A control tick longer than this is a stalled loop, not a tick."""

# The per-tick value objects below are NamedTuples: immutable, and built four
# times faster than frozen dataclasses, which counts at 100 Hz.


class Overlay(NamedTuple):
    """A vector a viewer may draw: from ``origin`` (3,) along ``vector`` (3,), base frame [m]."""

    name: str
    origin: np.ndarray
    vector: np.ndarray


class Status(NamedTuple):
    """What a control system says about itself after a tick. Vectors in the base frame.
    x2, z3 and the overlays are worked out when asked for: most ticks nobody asks."""

    mode: str
    mode_switches: int
    theta_align_rad: float
    pinch_pos: np.ndarray  # (3,)
    tool_rot: np.ndarray  # (3, 3), columns x1 y1 z1
    wrist_center: np.ndarray  # (3,)
    make_overlays: Callable[[], tuple[Overlay, ...]]
    vertical_cos: float
    """z3 is undefined when z1's horizontal length is below this."""
    waits_for_neutral: bool = False
    """The stick is ignored until it is back at neutral (a mode switch came while it was
    held: controllers/stick_after_switch.py)."""

    @property
    def overlays(self) -> tuple[Overlay, ...]:
        """The vectors a viewer may draw."""
        return self.make_overlays()

    @property
    def x2(self) -> np.ndarray:
        """(3,) x1 turned about z1 by theta_align."""
        return frame2_axes(self.tool_rot, self.theta_align_rad)[0]

    @property
    def z3(self) -> np.ndarray | None:
        """(3,) z1 projected on the horizontal plane and normalised; None when z1 is near vertical."""
        return horizontal_direction(self.tool_rot[:, 2], self.vertical_cos)


class ToolState(NamedTuple):
    """The tool as the kinematics sees it at one configuration, read once per tick."""

    pinch: np.ndarray  # (3,) [m]
    rot: np.ndarray  # (3, 3), columns x1 y1 z1
    wrist_center: np.ndarray  # (3,) [m]
    jacobian: np.ndarray  # (6, 7) of the pinch: [linear; angular]

    @classmethod
    def read(cls, kinematics: Kinematics) -> ToolState:
        pinch, rot = kinematics.pose("pinch")
        return cls(pinch, rot, kinematics.position("wrist_center"), kinematics.jacobian("pinch"))


class Motion(NamedTuple):
    """A commanded rigid motion of the tool: translate at ``velocity`` (3,) [m/s] and
    turn at ``omega`` (3,) [rad/s] about ``center`` (3,) [m] (None: the pinch)."""

    velocity: np.ndarray
    omega: np.ndarray
    center: np.ndarray | None = None


STILL = Motion(np.zeros(3), np.zeros(3))
"""No motion: what a system is asked for while no input arrives."""


class Command(NamedTuple):
    qd_rad_s: np.ndarray  # (7,) joint velocity command
    gripper: float  # 0 open ... 1 closed
    status: Status


def _checked_vector(value: np.ndarray, name: str) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.shape != (7,) or not np.isfinite(array).all():
        raise InvalidInputError(f"{name} must be 7 finite numbers (joints 1-7), got {value!r}")
    return array


class ControlSystem(ABC):
    """Shared machinery: buttons and modes, the tool reference, speed caps, differential IK.

    ``modes`` restricts a system to some of its modes (the ablation
    experiments: translation only, rotation only); the first one is where
    it starts.
    """

    name: ClassVar[str]
    tracks_roll: ClassVar[bool] = True
    """Whether the tool reference holds the roll about z1 (Point and Go levels it instead)."""
    uses_twist: ClassVar[bool] = True
    """Whether the stick's twist commands anything (SCL maps the two tilts only)."""

    def __init__(self, settings: ControlSettings | None = None, modes: tuple[str, ...] = MODES) -> None:
        self.settings = settings or ControlSettings()
        self.modes = self.checked_modes(modes)
        self.kinematics = Kinematics()
        self.ik = DifferentialIK(self.kinematics.lower_rad, self.kinematics.upper_rad, self.settings)
        self.ik.set_posture(HOME_Q_RAD)
        self.reference = ToolReference(self.settings)
        self.stick = StickGate()
        self.reset(HOME_Q_RAD)
        # Joint 7 turns about +-z1 (a fixed transform: the flange is flipped
        # against the bracelet), so a roll rate about z1 maps to it by a sign.
        self._joint7_sign = float(np.sign(self.tool.jacobian[3:, 6] @ self.tool.rot[:, 2]))

    @classmethod
    def checked_modes(cls, modes: tuple[str, ...]) -> tuple[str, ...]:
        """The modes this system runs in when asked for ``modes``; InvalidInputError
        for modes it cannot be restricted to."""
        if not modes or len(set(modes)) != len(modes) or set(modes) - set(MODES):
            raise InvalidInputError(f"modes must be distinct names from {MODES}, got {modes!r}")
        return tuple(modes)

    @classmethod
    def for_scene(
        cls, settings: ControlSettings | None, modes: tuple[str, ...], scene: str | None
    ) -> ControlSystem:
        """The system as it runs in ``scene`` (a scene's name; None: no scene in
        particular). The hand-written systems are the same in every scene."""
        return cls(settings, modes)

    @classmethod
    def identity_in(cls, scene: str | None) -> dict[str, str]:
        """What the system's commands in ``scene`` depend on besides its settings and
        modes (a trial records it, a replay runs it and checks it): for a hand-written
        system, what a mode does with a stick held through a switch into it."""
        return {STICK_AFTER_SWITCH: WAITS_FOR_NEUTRAL}

    @property
    def identity(self) -> dict[str, str]:
        """:meth:`identity_in` of the scene this system was made for, as it runs now
        (:meth:`run_as` may have chosen an older behaviour)."""
        return {STICK_AFTER_SWITCH: self.stick.behaviour}

    @classmethod
    def stated_identity(cls, recorded: Mapping[str, str]) -> dict[str, str]:
        """An identity a trial recorded, with what an older record left unsaid filled in,
        so that it compares with :attr:`identity` (a ControllerError for one this
        version cannot compare): a hand-written system's stick after a switch is
        ``taken-at-once`` where none is named (recorded before issue 18)."""
        return {**recorded, STICK_AFTER_SWITCH: stated_behaviour(recorded)}

    def run_as(self, stated: Mapping[str, str]) -> None:
        """Run with what a :meth:`stated_identity` chooses among the behaviours this
        version has (the stick after a switch), so that a replay of a trial recorded
        before a behaviour changed runs it as it ran."""
        if STICK_AFTER_SWITCH in stated:
            self.stick = StickGate(stated[STICK_AFTER_SWITCH])

    # --- the contract -------------------------------------------------------

    def reset(self, q: np.ndarray, gripper: float = 0.0) -> None:
        """Start afresh at joint positions ``q`` (7,) [rad]: first mode, no switches, and
        the gripper commanded ``gripper`` (0 open, 1 closed: a task that starts holding
        something, the rotation task's laser pointer)."""
        if gripper not in (0.0, 1.0):
            raise InvalidInputError(f"gripper must be 0 (open) or 1 (closed), got {gripper!r}")
        self._sense(_checked_vector(q, "q"))
        self.mode = self.modes[0]
        self.mode_switches = 0
        self.gripper = gripper
        self.theta_align_rad = 0.0
        self._held: frozenset[str] = frozenset()
        self.stick.waiting = False
        self._ramped_v, self._ramped_w = np.zeros(3), np.zeros(3)  # at the pinch
        self._last_jacobian = self.tool.jacobian
        self._on_reset()
        self._enter_mode()

    def step(self, q: np.ndarray, qd: np.ndarray, joystick: JoystickSample, dt: float) -> Command:
        """One control tick: joint positions (7,) [rad] and velocities (7,) [rad/s], a
        joystick sample and the tick length ``dt`` [s] → the command."""
        q = self._begin_tick(q, qd, joystick, dt)
        motion = self._control(joystick, dt) if self.stick.takes(joystick) else self._still()
        lever = None if motion.center is None else self.tool.pinch - motion.center
        pinch_velocity = motion.velocity if lever is None else motion.velocity + cross(motion.omega, lever)
        self._ramp(pinch_velocity, motion.omega, dt)
        twist, roll_rate, scale = self._track(self._ramped_v, self._ramped_w)
        # The Jacobian at mid-tick, extrapolated from its change over the last tick:
        # the command holds on average over the tick, not only at its start (with
        # the Jacobian at the start, a turn about the fingertips let them drift
        # 1.6 mm/s; with this one, 0.7 mm/s).
        jacobian = self.tool.jacobian
        mid_jacobian = 1.5 * jacobian - 0.5 * self._last_jacobian
        self._last_jacobian = jacobian
        qd_command, delivered = self.ik.solve(q, mid_jacobian, twist, dt, roll_rate * self._joint7_sign)
        self._advance_reference(scale * delivered, lever, motion.center, dt)
        return Command(qd_command, self.gripper, self.status())

    def status(self) -> Status:
        """Mode, frames and overlays at the configuration of the last reset or step."""
        return Status(
            mode=self.mode,
            mode_switches=self.mode_switches,
            theta_align_rad=self.theta_align_rad,
            pinch_pos=self.tool.pinch,
            tool_rot=self.tool.rot,
            wrist_center=self.tool.wrist_center,
            make_overlays=self._overlays(),
            vertical_cos=self.settings.vertical_cos,
            waits_for_neutral=self.stick.waiting,
        )

    def _begin_tick(self, q: np.ndarray, qd: np.ndarray, joystick: JoystickSample, dt: float) -> np.ndarray:
        """What every tick starts with: the inputs checked, the tool sensed at ``q``, the
        buttons pressed since the last tick acted on; ``q`` as an array (InvalidInputError
        for input that is not a tick's)."""
        q = _checked_vector(q, "q")
        _checked_vector(qd, "qd")
        if not isinstance(joystick, JoystickSample):
            raise InvalidInputError(f"joystick must be a JoystickSample, got {type(joystick).__name__}")
        if not (math.isfinite(dt) and 0.0 < dt <= MAX_DT_S):
            raise InvalidInputError(f"dt must be in (0, {MAX_DT_S}] s, got {dt!r}")
        self._sense(q)
        self._press(joystick.buttons - self._held)
        self._held = joystick.buttons
        return q

    # --- what each system defines -------------------------------------------

    @abstractmethod
    def _control(self, joystick: JoystickSample, dt: float) -> Motion:
        """The motion the joystick commands. A system may also set the reference
        directly (position control)."""

    def _still(self) -> Motion:
        """The motion of a tick that takes no stick (nobody at it, or it waits for neutral
        after a mode switch): none, the tool holds where it is."""
        return STILL

    def _roll_rate(self, twist: np.ndarray) -> float:
        """Extra roll about z1 [rad/s], by joint 7, on top of ``twist`` (6,) (default: none)."""
        return 0.0

    def _on_reset(self) -> None:  # noqa: B027 - optional hook
        """Set the system's own state at reset, before the first mode is entered."""

    def _on_enter(self) -> None:  # noqa: B027 - optional hook
        """Called on entering a mode (at reset and on each switch)."""

    def _overlays(self) -> Callable[[], tuple[Overlay, ...]]:
        """A maker of this tick's overlays (none by default)."""
        return tuple

    # --- shared machinery ---------------------------------------------------

    def _sense(self, q: np.ndarray) -> None:
        self.kinematics.update(q)
        self.tool = ToolState.read(self.kinematics)

    def _press(self, pressed: frozenset[str]) -> None:
        if "mode" in pressed and len(self.modes) > 1:
            self.mode = self.modes[(self.modes.index(self.mode) + 1) % len(self.modes)]
            self.mode_switches += 1
            self.stick.switched()
            self._enter_mode()
        if "open" in pressed:
            self.gripper = 0.0
        if "close" in pressed:
            self.gripper = 1.0

    def _enter_mode(self) -> None:
        """The tool holds where it is when a mode begins."""
        self.reference.hold(self.tool.pinch, self.tool.rot)
        self._on_enter()

    def _track(self, pinch_velocity: np.ndarray, omega: np.ndarray) -> tuple[np.ndarray, float, float]:
        """This tick's tool twist (6,) [pinch velocity; omega], joint-7 roll rate and the
        scale applied to the commanded motion (``pinch_velocity``, ``omega``, within
        the caps already): the motion plus feedback toward the reference, capped
        together with the roll."""
        feedback_v, feedback_w = self.reference.feedback(self.tool.pinch, self.tool.rot, self.tracks_roll)
        twist = np.empty(6)
        twist[:3] = pinch_velocity + feedback_v
        twist[3:] = omega + feedback_w
        roll_rate = self._roll_rate(twist)
        # |omega + roll z1|, the tool's whole angular speed, without forming the vector
        omega_total = twist[3:]
        spin = math.sqrt(
            max(
                0.0,
                float(omega_total @ omega_total)
                + roll_rate * (2.0 * float(omega_total @ self.tool.rot[:, 2]) + roll_rate),
            )
        )
        scale = self._cap_scale(norm(twist[:3]), spin)
        if scale < 1.0:
            twist *= scale
            roll_rate *= scale
        return twist, roll_rate, scale

    def _ramp(self, pinch_velocity: np.ndarray, omega: np.ndarray, dt: float) -> None:
        """Move the ramped motion (``_ramped_v`` at the pinch, ``_ramped_w``) toward the
        commanded one, capped first, its change limited to the acceleration caps, or
        to the larger deceleration caps while it slows down.

        The ramp runs on the motion as seen at the pinch, so that a motion about
        another centre (the sweep's wrist centre) and one about the pinch blend
        without a jump when the mode changes. Capping before the ramp makes a
        release start slowing at once (a sweep commanded past the cap would
        otherwise coast at full speed while the ramp came down to it).
        """
        settings = self.settings
        cap = self._cap_scale(norm(pinch_velocity), norm(omega))
        if cap < 1.0:
            pinch_velocity, omega = cap * pinch_velocity, cap * omega
        dv, dw = pinch_velocity - self._ramped_v, omega - self._ramped_w
        linear, angular = norm(dv) / dt, norm(dw) / dt
        excess = max(linear / settings.linear_accel_m_s2, angular / settings.angular_accel_rad_s2)
        if excess <= 1.0:  # within one tick's acceleration (and at a steady speed)
            self._ramped_v, self._ramped_w = pinch_velocity, omega
            return
        # a step of the deceleration's size instead, if it slows the motion down
        slowing = max(1.0, linear / settings.linear_decel_m_s2, angular / settings.angular_decel_rad_s2)
        v, w = self._ramped_v + dv / slowing, self._ramped_w + dw / slowing
        if v @ v <= self._ramped_v @ self._ramped_v and w @ w <= self._ramped_w @ self._ramped_w:
            self._ramped_v, self._ramped_w = v, w
        else:
            self._ramped_v, self._ramped_w = self._ramped_v + dv / excess, self._ramped_w + dw / excess

    def _advance_reference(
        self, fraction: float, lever: np.ndarray | None, center: np.ndarray | None, dt: float
    ) -> None:
        """Move the reference as the arm is asked to move: the ramped motion, times the
        ``fraction`` of it this tick's command delivers (the caps with feedback, and a
        joint limit or speed limit slowing the arm: a blocked arm leaves its reference
        where it is, not ahead)."""
        velocity, omega = self._ramped_v, self._ramped_w
        if fraction != 1.0:
            velocity, omega = fraction * velocity, fraction * omega
        if lever is not None:
            velocity = velocity - cross(omega, lever)
        self.reference.move(velocity, omega, dt, center)

    def _cap_scale(self, linear_m_s: float, angular_rad_s: float) -> float:
        """The one end-effector speed cap of every system, as a uniform scale (the twist
        keeps its axis), from the pinch speed and the tool's whole angular speed."""
        linear = linear_m_s / self.settings.linear_speed_m_s
        angular = angular_rad_s / self.settings.angular_speed_rad_s
        return 1.0 / max(1.0, linear, angular)
