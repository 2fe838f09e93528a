"""Differential IK: a desired tool twist to joint velocities, within the joint limits.

Damped least squares on the 6 x 7 pinch Jacobian, a weak null-space pull
toward a comfortable posture, and then the joint limits: datasheet speeds by
uniform scaling (the motion keeps its direction); joint ranges by fixing the
joints that would cross them and solving again with the others, and where
the others cannot take up the whole twist, by slowing the whole motion
instead (the tool slows to a stop on its path rather than drifting off it).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

from controllers.settings import ControlSettings
from scenes.robot import JOINT_SPEED_LIMIT_RAD_S

POSTURE_WEIGHTS = np.array([1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0])
"""The posture pull acts on the shoulder and elbow (joints 1-4): the arm's one
redundant degree of freedom is the elbow's swivel. On the wrist it would only
fight the task, and near the wrist singularity (joint 6 at 0) the damping lets
that fight leak into the tool's motion (measured: 7 cm of sag)."""
EYE_6 = np.eye(6)
INVERSE_SPEED_LIMIT = 1.0 / JOINT_SPEED_LIMIT_RAD_S
TWIST_TOLERANCE = 0.02
"""Joints re-solved around a saturated one must reach the twist within 2 %."""


def solve_spd(matrix: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve ``matrix @ x = rhs`` for a symmetric positive definite matrix by Cholesky.

    LAPACK's dposv directly: numpy.linalg.solve costs 4x as much on a 6 x 6,
    most of it per-call overhead, and this runs every control tick.
    """
    _, solution, info = lapack.dposv(matrix, rhs)
    if info != 0:
        raise np.linalg.LinAlgError(f"damped Jacobian system not positive definite (LAPACK info {info})")
    return solution


class DifferentialIK:
    """Solves J qdot = twist for qdot (7,) [rad/s], never driving a joint past its range."""

    def __init__(self, lower_rad: np.ndarray, upper_rad: np.ndarray, settings: ControlSettings) -> None:
        self.settings = settings
        self.posture_rad = np.zeros(7)
        self._damping = settings.ik_damping * EYE_6
        # (7,) where each joint stops [rad]; -inf / inf for continuous joints
        self._low_stop = lower_rad + settings.limit_margin_rad
        self._high_stop = upper_rad - settings.limit_margin_rad
        limited = np.flatnonzero(np.isfinite(lower_rad) | np.isfinite(upper_rad))
        self._limited = [(int(i), float(self._low_stop[i]), float(self._high_stop[i])) for i in limited]
        self._posture_gains = settings.posture_gain_per_s * POSTURE_WEIGHTS
        self._task_weights = np.array([settings.linear_weight_per_m] * 3 + [1.0] * 3)

    def set_posture(self, q_rad: np.ndarray) -> None:
        """The comfortable posture the null space pulls toward (7,) [rad]."""
        self.posture_rad = np.array(q_rad, dtype=float)

    def joint_velocity_bounds(self, q: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Per-joint (low, high) velocity bounds (7,) [rad/s] from speed limits and ranges."""
        gain = min(self.settings.limit_gain_per_s, 1.0 / dt)  # never past the limit in one tick
        low = np.maximum(-JOINT_SPEED_LIMIT_RAD_S, gain * (self._low_stop - q))
        high = np.minimum(JOINT_SPEED_LIMIT_RAD_S, gain * (self._high_stop - q))
        return low, np.maximum(high, low)  # a joint inside its margin may only move out

    def _within_ranges(self, q: np.ndarray, qd: np.ndarray, dt: float) -> bool:
        """Whether ``qd`` (within the speed limits already) keeps every limited joint
        inside its bounds: the check of :meth:`joint_velocity_bounds`, on the few
        joints that have ranges, in plain floats (this runs every tick)."""
        gain = min(self.settings.limit_gain_per_s, 1.0 / dt)
        q_list, qd_list = q.tolist(), qd.tolist()
        for i, low_stop, high_stop in self._limited:
            rate = qd_list[i]
            if rate < gain * (low_stop - q_list[i]) or rate > gain * (high_stop - q_list[i]):
                return False
        return True

    def solve(
        self, q: np.ndarray, jacobian: np.ndarray, twist: np.ndarray, dt: float, joint7_extra: float = 0.0
    ) -> tuple[np.ndarray, float]:
        """Joint velocities (7,) [rad/s] for ``twist`` (6,) = [linear velocity of the
        Jacobian's point; angular velocity], base frame, plus ``joint7_extra`` [rad/s]
        on joint 7 (Point and Go's levelling, a roll the twist does not hold), and the
        fraction of the twist they deliver: below 1 where a joint's speed limit or
        range slows the whole motion on its path (0 when it is blocked)."""
        # Weighted damped least squares with a null-space bias b (the posture pull):
        # qd = b + Jw^T (Jw Jw^T + l I)^-1 W (twist - J b), Jw = W J, one 6 x 6 solve.
        posture_error = (self.posture_rad - q + np.pi) % (2 * np.pi) - np.pi  # wrapped to [-pi, pi)
        bias = self._posture_gains * posture_error
        weighted = self._task_weights[:, None] * jacobian
        residual = self._task_weights * (twist - jacobian @ bias)
        qd = bias + weighted.T @ solve_spd(weighted @ weighted.T + self._damping, residual)
        qd[6] += joint7_extra
        fraction = 1.0
        speed_ratio = (np.abs(qd) * INVERSE_SPEED_LIMIT).max()
        if speed_ratio > 1.0:
            qd /= speed_ratio
            fraction = 1.0 / speed_ratio
        if self._within_ranges(q, qd, dt):
            return qd, fraction
        low, high = self.joint_velocity_bounds(q, dt)
        wanted = weighted @ qd
        resolved = np.minimum(np.maximum(self._saturate(weighted, wanted, qd.copy(), low, high), low), high)
        miss = weighted @ resolved - wanted
        if float(miss @ miss) <= (TWIST_TOLERANCE**2) * float(wanted @ wanted):
            return resolved, fraction
        slowed = scale_into(qd, low, high)
        return np.minimum(np.maximum(qd * slowed, low), high), fraction * slowed

    def _saturate(
        self, jacobian: np.ndarray, twist: np.ndarray, qd: np.ndarray, low: np.ndarray, high: np.ndarray
    ) -> np.ndarray:
        """Fix joints at their bounds one round at a time; the free joints take up the
        (weighted) twist."""
        fixed = np.zeros(7, dtype=bool)
        for _ in range(7):
            outside = ~fixed & ((qd < low) | (qd > high))
            if not outside.any():
                break
            fixed |= outside
            qd = np.where(fixed, np.clip(qd, low, high), qd)
            free = ~fixed
            if not free.any():
                break
            j_free = jacobian[:, free]
            remaining = twist - jacobian[:, fixed] @ qd[fixed]
            qd[free] = j_free.T @ solve_spd(j_free @ j_free.T + self._damping, remaining)
        return qd


def scale_into(qd: np.ndarray, low: np.ndarray, high: np.ndarray) -> float:
    """The largest s in [0, 1] with s * qd inside [low, high] wherever the bounds hold 0."""
    with np.errstate(divide="ignore", invalid="ignore"):
        limits = np.where(qd > 0, high / qd, np.where(qd < 0, low / qd, np.inf))
    limits = np.where(limits >= 0, limits, 0.0)  # a bound on the wrong side of 0 stops that joint
    return float(min(1.0, limits.min()))
