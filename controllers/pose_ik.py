"""Inverse kinematics to a pose: joint positions that put a frame at a target.

Used offline (scripted demonstrations, tests, start poses); the real-time
control systems use differential IK instead.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from controllers.errors import IKError
from controllers.kinematics import Kinematics

POSITION_TOL_M = 1e-6
ROTATION_TOL_RAD = 1e-5
DAMPING = 1e-3
"""Damped least squares regulariser (squared): keeps steps bounded near singularities."""
MAX_STEP_RAD = 0.2
"""Largest joint change per iteration, so the solution stays near the seed's branch."""


def solve_pose(
    kinematics: Kinematics,
    frame: str,
    target_pos: np.ndarray,
    target_rot: np.ndarray | None,
    q_seed: np.ndarray,
    max_iterations: int = 300,
) -> np.ndarray:
    """Joint positions (7,) [rad] that put ``frame`` at ``target_pos`` (3,) and, unless
    None, orientation ``target_rot`` (3, 3), both in the base frame, starting from
    ``q_seed`` and staying inside the joint ranges. Raises IKError if it does not converge.
    """
    q = np.array(q_seed, dtype=float)
    rows = slice(0, 6) if target_rot is not None else slice(0, 3)
    for _ in range(max_iterations):
        kinematics.update(q)
        error = np.zeros(6)
        error[:3] = target_pos - kinematics.position(frame)
        if target_rot is not None:
            error[3:] = pin.log3(target_rot @ kinematics.rotation(frame).T)
        if np.linalg.norm(error[:3]) < POSITION_TOL_M and np.linalg.norm(error[3:]) < ROTATION_TOL_RAD:
            return q
        jacobian = kinematics.jacobian(frame)[rows]  # (k, 7)
        regularised = jacobian @ jacobian.T + DAMPING * np.eye(jacobian.shape[0])
        step = jacobian.T @ np.linalg.solve(regularised, error[rows])
        step *= min(1.0, MAX_STEP_RAD / max(np.abs(step).max(), 1e-12))
        q = np.clip(q + step, kinematics.lower_rad, kinematics.upper_rad)
    raise IKError(f"no joint solution puts {frame!r} at {np.round(target_pos, 4).tolist()} from this seed")
