"""Point and Go mode switching (paper, Methods) and its velocity-controlled ablation.

Translation mode: ``y`` travels along z3, where the gripper points, at
constant orientation; ``twist`` moves vertically; ``x`` sweeps: the tool
turns about y3, the vertical through the wrist centre, which turns the
pointing direction and moves the fingertips but not the wrist centre.

Rotation mode (``png``, position control): entering stores the tool's
orientation as home; the tilts set a goal turned from home about x2 and y2
by tilt x alpha, and the tool follows the goal, so a neutral stick returns
it home. The tilt is taken within the unit disc, so no deflection, a full
diagonal included, turns the goal more than alpha (the paper's "maximal
angular displacement of +-alpha"). ``twist`` changes theta_align, which rolls the gripper through the
joint-7 controller. Leaving the mode keeps the orientation reached.

Directions: forward tilt pitches the gripper down, right tilt turns it to
the right (in the sweep and in rotation mode alike); twist counter-clockwise
raises theta_align.

In both modes joint 7 keeps x2 horizontal: its rate is proportional to the
height of x2's tip above the tool origin, driven to zero (y2 points up), with a
feed-forward. The paper names a PID controller for joint 7 and for the rotation
goal; both are proportional here (a departure: docs/control.md).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from controllers.frames import frame2_axes, horizontal_direction, level_theta_align
from controllers.joystick import JoystickSample
from controllers.reference import pointing_error
from controllers.system import STILL, ControlSystem, Motion, Overlay

LEVEL_FEEDFORWARD_MIN = 0.2
"""Below this y2_z (z1 within ~12 degrees of vertical, where every x2 is nearly
level anyway) the levelling feed-forward is off: it would divide by ~0."""
POINTER_LENGTH_M = 0.15
"""Length of the pointing arrow (z3) and of the rotation goal vector drawn for viewers."""


class PointAndGo(ControlSystem):
    name = "png"
    tracks_roll = False

    def _on_reset(self) -> None:
        rot = self.tool.rot
        # Keep the start roll (the paper's joint-7 noise): start with x2 already level.
        self.theta_align_rad = level_theta_align(rot)
        # Pointing straight up or down at the start, z3 is undefined: go along
        # x1 (then horizontal) until the gripper points somewhere.
        z3 = horizontal_direction(rot[:, 2], self.settings.vertical_cos)
        self._z3: np.ndarray = z3 if z3 is not None else rot[:, 0] * np.array([1.0, 1.0, 0.0])
        self._z3 /= np.linalg.norm(self._z3)
        self._goal_z: np.ndarray | None = None  # (3,) the rotation goal's pointing axis
        self._last_rot = rot
        self._theta_rate = 0.0

    def _on_enter(self) -> None:
        self._home_rot = self.tool.rot
        # The goal turns about home's level frame 2: x2 horizontal, y2 up.
        self._home_axes = frame2_axes(self._home_rot, level_theta_align(self._home_rot))
        # the goal of a neutral stick, and of one held through the switch (ignored until
        # neutral: controllers/stick_after_switch.py)
        self._goal_z = self._home_rot[:, 2]

    def _control(self, joystick: JoystickSample, dt: float) -> Motion:
        self._update_z3(self.tool.rot)
        self._theta_rate = 0.0
        if self.mode == "translation":
            return self._translate(joystick, dt)
        self._theta_rate = self.settings.angular_speed_rad_s * joystick.twist
        self.theta_align_rad += self._theta_rate * dt
        return self._rotate(joystick)

    def _still(self) -> Motion:
        # theta_align holds too: joint 7 levels x2 with no feed-forward of a twist made
        # on an earlier tick (which would roll the gripper while nobody drives it)
        self._theta_rate = 0.0
        return STILL

    def _translate(self, joystick: JoystickSample, dt: float) -> Motion:
        speed = self.settings.linear_speed_m_s
        forward, up = speed * joystick.y, speed * joystick.twist
        z3_x, z3_y, _ = self._z3.tolist()
        velocity = np.array([forward * z3_x, forward * z3_y, up])
        # right tilt turns right: clockwise seen from above
        sweep = np.array([0.0, 0.0, -self.settings.angular_speed_rad_s * joystick.x])
        return Motion(velocity, sweep, center=self.tool.wrist_center)

    def _rotate(self, joystick: JoystickSample) -> Motion:
        """Position control: turn the pointing axis toward the goal, at the orientation
        gain times the angle left (capped, and ramped like any motion, so a jump of
        the goal neither kicks the arm nor overshoots), about the fingertips."""
        x2, y2 = self._home_axes
        x, y = joystick.tilt  # within the unit disc: no deflection turns the goal past alpha
        turn = self.settings.alpha_rad * (y * x2 - x * y2)
        self._goal_z = pin.exp3(turn) @ self._home_rot[:, 2]
        error = pointing_error(self.reference.rot[:, 2], self._goal_z)
        return Motion(np.zeros(3), self.settings.orientation_gain_per_s * error)

    def _update_z3(self, rot: np.ndarray) -> None:
        """z3 from the pointing axis; while that is near vertical, the last valid z3,
        turned with the tool (a sweep still turns the direction of travel)."""
        z3 = horizontal_direction(rot[:, 2], self.settings.vertical_cos)
        if z3 is None:
            turned = horizontal_direction((rot @ self._last_rot.T) @ self._z3, 1e-9)
            z3 = self._z3 if turned is None else turned
        self._z3 = z3
        self._last_rot = rot

    def _roll_rate(self, twist: np.ndarray) -> float:
        """The joint-7 controller: roll about z1 [rad/s] that keeps x2 level.

        Feedback drives the height of x2's tip above the tool origin (x2_z) to
        zero. Feed-forward cancels what this tick's rotation and theta_align
        change will do to x2_z: a roll r changes it at r * y2_z, the tool's
        rotation omega at (omega x x2)_z, theta_align at its rate * y2_z.
        """
        # frame2_axes, inlined on floats: this runs every tick, and the arrays
        # it builds cost more than the whole levelling law.
        c, s = math.cos(self.theta_align_rad), math.sin(self.theta_align_rad)
        (r00, r01, _), (r10, r11, _), (r20, r21, _) = self.tool.rot.tolist()
        x2_x, x2_y, x2_z = c * r00 + s * r01, c * r10 + s * r11, c * r20 + s * r21  # x2 = c x1 + s y1
        y2_z = c * r21 - s * r20  # y2 = c y1 - s x1
        rate = -self.settings.level_gain_per_s * x2_z - self._theta_rate
        if y2_z > LEVEL_FEEDFORWARD_MIN:
            omega_x, omega_y, _ = twist[3:].tolist()
            rate -= (omega_x * x2_y - omega_y * x2_x) / y2_z
        return rate

    def _overlays(self) -> Callable[[], tuple[Overlay, ...]]:
        pinch, z3 = self.tool.pinch, self._z3
        goal = self._goal_z if self.mode == "rotation" else None

        def overlays() -> tuple[Overlay, ...]:
            pointing = Overlay("pointing", pinch, POINTER_LENGTH_M * z3)
            if goal is None:
                return (pointing,)
            return pointing, Overlay("rotation_goal", pinch, POINTER_LENGTH_M * goal)

        return overlays


class PointAndGoVelocity(PointAndGo):
    """The ablation: rotation mode under velocity control (tilts give angular velocity
    about x2 and y2), everything else as Point and Go."""

    name = "png-vel"

    def _rotate(self, joystick: JoystickSample) -> Motion:
        x2, y2 = frame2_axes(self.tool.rot, self.theta_align_rad)
        speed = self.settings.angular_speed_rad_s
        x, y = joystick.tilt  # the same stick as png's: a full diagonal turns at the cap, as an axis does
        return Motion(np.zeros(3), (speed * y) * x2 - (speed * x) * y2)
