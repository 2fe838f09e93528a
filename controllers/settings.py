"""The numbers that shape every control system, each with where it comes from."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from controllers.errors import InvalidInputError


@dataclass(frozen=True)
class ControlSettings:
    """Settings of a control system. Units are in the names."""

    linear_speed_m_s: float = 0.10
    """Pinch speed at full stick. The paper limited every system to the same
    end-effector velocities; 0.10 m/s is this project's default."""
    angular_speed_rad_s: float = 0.6
    """Tool angular speed at full stick, the same for every system; as the linear cap,
    0.6 rad/s is this project's default (the paper gives no number)."""
    linear_accel_m_s2: float = 1.0
    """Largest change of the commanded velocity per second: full speed in 0.1 s
    (the joystick's steps would otherwise kick the servos)."""
    angular_accel_rad_s2: float = 6.0
    """Largest change of the commanded angular velocity per second: full speed in 0.1 s."""
    linear_decel_m_s2: float = 3.0
    """Largest change of the commanded velocity per second while it slows down: a
    release stops from full speed in 33 ms, 1.7 mm (issue 8: the pinch still within
    0.10 s and 6 mm of a release, servo transients included)."""
    angular_decel_rad_s2: float = 18.0
    """The same for the angular velocity: three times the acceleration."""
    alpha_rad: float = math.radians(45.0)
    """Point and Go position-controlled rotation: the goal at full tilt is
    alpha from home (paper: 45 degrees)."""
    level_gain_per_s: float = 8.0
    """Joint-7 levelling: joint-7 rate [rad/s] per unit height of x2's tip
    above the tool origin (x2 is a unit vector). 8/s settles in ~0.4 s, well
    inside the servo's ~70 rad/s bandwidth."""
    position_gain_per_s: float = 4.0
    """Pull of the pinch toward its reference pose, so motion does not drift."""
    orientation_gain_per_s: float = 4.0
    """Pull of the tool's orientation toward its reference (and toward the
    goal in position-controlled rotation)."""
    leash_m: float = 0.02
    """The reference never runs further than this ahead of the pinch (when
    the arm is blocked by contact or a limit, the reference waits)."""
    leash_rad: float = math.radians(10.0)
    ik_damping: float = 1e-3
    """Damped least squares (squared damping): bounded joint speeds near singularities."""
    linear_weight_per_m: float = 10.0
    """IK weight of the pinch's linear velocity against the angular one: 1 cm
    counts as much as 0.1 rad. Near a singularity the damped solution gives
    up orientation before position: the fingertips hold still while the
    wrist passes joint 6 = 0 (equal weights: 7 cm of sag there)."""
    posture_gain_per_s: float = 0.5
    """Weak null-space pull toward the comfortable posture (the start pose)."""
    limit_margin_rad: float = math.radians(3.0)
    """Joints stop this far inside their range."""
    limit_gain_per_s: float = 10.0
    """Approach to a joint limit slows as exp(-t * this) instead of stopping dead."""
    vertical_cos: float = 0.05
    """Below this horizontal length of the pointing axis (within ~3 degrees of
    vertical), z3 is undefined and Point and Go keeps the last valid one."""

    def __post_init__(self) -> None:
        for field in fields(self):
            value = getattr(self, field.name)
            if not math.isfinite(value) or value <= 0:
                raise InvalidInputError(f"setting {field.name} must be a positive number, got {value!r}")
