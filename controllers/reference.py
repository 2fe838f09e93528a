"""The tool's reference pose: where the commands say the pinch should be.

Joystick commands move the reference; the arm is steered toward it with
feedback, so that integrating velocity commands does not drift (vertical
sag while travelling, orientation creep). The reference waits while the arm
is more than a leash behind it (contact, joint limits, a singularity), and
the feedback is saturated at the leash, so a blocked arm neither winds up
nor runs away afterwards, and a disturbed arm returns to where it was.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from controllers.settings import ControlSettings
from controllers.vec3 import cross, norm

NO_STEP = np.zeros(3)
NO_STEP.setflags(write=False)
"""The half step of a reference that did not move (read only)."""


class ToolReference:
    """Reference pinch position (3,) and tool rotation (3, 3), base frame."""

    def __init__(self, settings: ControlSettings) -> None:
        self.settings = settings
        self.pos = np.zeros(3)
        self.rot = np.eye(3)
        self._behind = False
        self._half_step = NO_STEP  # half of the last move's displacement [m]
        self._half_turn: np.ndarray | None = None  # half of its turn [rad]; None: none
        # the arm's pose and the errors past their leash at the last feedback
        self._arm_pos, self._arm_rot = self.pos, self.rot
        self._past_leash_pos, self._past_leash_rot = np.zeros(3), np.zeros(3)

    def hold(self, pos: np.ndarray, rot: np.ndarray) -> None:
        """Make the current pose the reference."""
        self.pos = np.array(pos, dtype=float)
        self.rot = np.array(rot, dtype=float)
        self._behind = False
        self._half_step = NO_STEP
        self._half_turn = None

    def move(
        self, velocity: np.ndarray, omega: np.ndarray, dt: float, center: np.ndarray | None = None
    ) -> None:
        """Advance by a twist held for ``dt``: translate at ``velocity`` (3,) [m/s] and turn
        at ``omega`` (3,) [rad/s] about ``center`` (3,) (default: the reference pinch).
        Does nothing while the arm is more than a leash behind (see :meth:`feedback`),
        unless the motion leads back toward the arm: then the block is over (the
        stick turned away from the contact), the reference starts again from the
        arm's pose, and no pull toward the obstacle slows the way out."""
        if self._behind:
            if not self._leads_back(velocity, omega, center):
                self._half_step, self._half_turn = NO_STEP, None
                return
            self.hold(self._arm_pos, self._arm_rot)
        if not omega.any():
            self._half_turn = None
            if velocity.any():
                self._half_step = (0.5 * dt) * velocity
                self.pos = self.pos + velocity * dt
            else:
                self._half_step = NO_STEP
            return
        start = self.pos
        self._half_turn = (0.5 * dt) * omega
        turn = pin.exp3(omega * dt)
        pivot = self.pos if center is None else center
        self.pos = pivot + turn @ (self.pos - pivot) + velocity * dt
        self.rot = turn @ self.rot
        self._half_step = 0.5 * (self.pos - start)

    def feedback(self, pos: np.ndarray, rot: np.ndarray, track_roll: bool) -> tuple[np.ndarray, np.ndarray]:
        """Corrective linear (3,) [m/s] and angular (3,) [rad/s] velocities toward the
        reference, from the arm's pose; each error is saturated at its leash.

        The robot's velocity interface reaches each command by the end of its
        tick, so the arm moves half a tick's motion less than the reference at
        each change of speed, and at a steady speed keeps half a tick behind
        it: the tool is compared with the reference less half its last move
        (else, after a stop, the feedback would still be closing that half
        tick, 0.5 mm at full speed, at 2 mm/s; and in a sweep the orientation's
        half tick, pulled in about the pinch, moved the wrist centre 0.4 mm).

        With ``track_roll`` false only the pointing axis z1 is corrected, and
        roll about it is left to another controller (Point and Go's joint 7).
        """
        settings = self.settings
        error_pos = self.pos - self._half_step - pos
        half_turn = self._half_turn
        if track_roll:
            error_rot = pin.log3(self.rot @ rot.T)
            if half_turn is not None:
                error_rot = error_rot - half_turn  # to first order in the half turn (mrad)
        else:
            goal = self.rot[:, 2] if half_turn is None else self.rot[:, 2] - cross(half_turn, self.rot[:, 2])
            error_rot = pointing_error(rot[:, 2], goal)
        distance, angle = norm(error_pos), norm(error_rot)
        self._behind = distance > settings.leash_m or angle > settings.leash_rad
        if self._behind:
            self._arm_pos, self._arm_rot = pos, rot
            self._past_leash_pos = error_pos if distance > settings.leash_m else np.zeros(3)
            self._past_leash_rot = error_rot if angle > settings.leash_rad else np.zeros(3)
        # gain x error, the error saturated at its leash
        position_scale = settings.position_gain_per_s * min(1.0, settings.leash_m / max(distance, 1e-300))
        rotation_scale = settings.orientation_gain_per_s * min(1.0, settings.leash_rad / max(angle, 1e-300))
        return position_scale * error_pos, rotation_scale * error_rot

    def _leads_back(self, velocity: np.ndarray, omega: np.ndarray, center: np.ndarray | None) -> bool:
        """Whether the motion would shrink an error that is past its leash."""
        at_reference = velocity if center is None else velocity + cross(omega, self.pos - center)
        return float(at_reference @ self._past_leash_pos) < 0.0 or float(omega @ self._past_leash_rot) < 0.0


def pointing_error(z_now: np.ndarray, z_goal: np.ndarray) -> np.ndarray:
    """Rotation vector (3,) of the shortest turn taking unit ``z_now`` to unit ``z_goal``."""
    axis = cross(z_now, z_goal)
    sine = norm(axis)
    if sine < 1e-12:
        return np.zeros(3)
    a0, a1, a2 = z_now.tolist()
    b0, b1, b2 = z_goal.tolist()
    return axis * (math.atan2(sine, a0 * b0 + a1 * b1 + a2 * b2) / sine)
