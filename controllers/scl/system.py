"""SCL, State-Conditioned Linear Maps (Przystupa et al., ICRA 2023), as a control system.

The task's trained network gives, at the arm's joint angles s, a 7 x 2 matrix
Q(s); the stick's two tilts a = (x, y) command the joint velocities
q̇ = g(s) Q(s) a. Twist is unused, and there are no modes: one map drives the
whole arm, and the gripper keeps its open and close buttons.

The gain. Training fits only the span of Q(s) (the projection loss is the
same for Q and for Q M with any invertible 2 x 2 M), so the size of Q's
columns means nothing and changes from state to state. The gain g(s) makes it
mean something: full stick in the map's fastest direction moves at the first
limit it meets, the pinch's speed cap, the tool's turn cap or a joint's
datasheet speed, and every other deflection proportionally slower. A
participant gets the same top speed as with every other system, wherever
the arm is, and half a tilt is half as fast. The stick's square is taken as a
disc (`JoystickSample.tilt`: a diagonal at full tilt is as fast as full forward).

Then, as every system: the tilt is ramped (full speed in 0.1 s, a release
stops three times faster, from the acceleration settings), the one speed cap
on the pinch Jacobian, the joints' datasheet speeds and the joint-range
protection of the differential IK, each by scaling the whole command, so the
arm slows along the map's direction instead of leaving it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from controllers.diff_ik import scale_into
from controllers.errors import ControllerError, InvalidInputError
from controllers.joystick import JoystickSample
from controllers.scl.model import DIGEST_METHOD, SCLModel, load_task_model
from controllers.settings import ControlSettings
from controllers.system import MODES, Command, ControlSystem, Motion
from controllers.vec3 import norm
from scenes.robot import JOINT_SPEED_LIMIT_RAD_S

SCL_MODE = "scl"
"""SCL's one mode: the mode button does nothing, and no switch is ever counted."""
SCENE_WEIGHTS: dict[str, str] = {
    "banana": "banana",
    "cereal": "cereal",
    "cabinet": "cabinet",
    "practice": "banana",
}
"""The task whose weights SCL runs with in each scene: the user study's three have
their own; the tutorial's practice scene (a pick and place) takes the banana's."""
DIGEST_METHOD_KEY = "scl_digest_method"
"""The identity's key that names how its digest was computed (:data:`DIGEST_METHOD`)."""
DIGEST_METHOD_UNSTATED = "weights-sha256-v1"
"""The method of an identity recorded without :data:`DIGEST_METHOD_KEY` (trials before
issue 17): the digest of the weights, as v1 computes it, from 2026-12-21 on. (In the
half hour before, a trial's digest was of the weights file's bytes: no weights digest
equals one, so such a trial's replay is refused as having run other weights.)"""
KNOWN_DIGEST_METHODS = (DIGEST_METHOD,)
"""The methods this version computes; a recorded identity of another is refused."""
MIN_LIMIT_SHARE = 1e-9
"""A map whose unit tilt uses less than this share of every limit moves nothing (Q(s) is
zero there): SCL commands no motion rather than divide by it."""
STILL_Q = np.zeros(7)
INVERSE_SPEED_LIMIT = 1.0 / JOINT_SPEED_LIMIT_RAD_S


class NoWeightsForSceneError(ControllerError, ValueError):
    """SCL asked for in a scene it has no trained weights for."""

    def __init__(self, scene: str | None) -> None:
        where = ", ".join(
            f"{name} ({task}'s)" if name != task else name for name, task in SCENE_WEIGHTS.items()
        )
        asked = "no scene" if scene is None else f"scene {scene!r}"
        super().__init__(
            f"scl runs with a task's trained weights, so only in the scenes {where}; got {asked}"
        )


class UnknownDigestMethodError(ControllerError, ValueError):
    """A recorded SCL identity whose digest was computed by a method this version does not know."""

    def __init__(self, method: str) -> None:
        super().__init__(
            f"its SCL weights digest was computed by the method {method!r}, which this version does not"
            f" know (it computes {', '.join(KNOWN_DIGEST_METHODS)}), so it cannot tell whether this"
            " installation's weights are the ones the trial ran with"
        )


class SCLSystem(ControlSystem):
    """q̇ = g(s) Q(s) a for the stick's tilts a = (x, y); ``model`` gives Q(s)."""

    name = "scl"
    uses_twist = False

    def __init__(
        self, model: SCLModel, settings: ControlSettings | None = None, modes: tuple[str, ...] = MODES
    ) -> None:
        self.model = model
        super().__init__(settings, modes)
        settings = self.settings
        # Tilt [1/s] per second: with full tilt at the cap, these are the acceleration settings.
        self._rise_per_s = min(
            settings.linear_accel_m_s2 / settings.linear_speed_m_s,
            settings.angular_accel_rad_s2 / settings.angular_speed_rad_s,
        )
        self._fall_per_s = min(
            settings.linear_decel_m_s2 / settings.linear_speed_m_s,
            settings.angular_decel_rad_s2 / settings.angular_speed_rad_s,
        )

    @classmethod
    def checked_modes(cls, modes: tuple[str, ...]) -> tuple[str, ...]:
        """SCL has one mode. Asked for its own, or for every mode (what a mode-switching
        system runs in by default: nothing restricted), it runs in it; a restriction
        to some modes (the ablations) is refused."""
        if tuple(modes) in ((SCL_MODE,), MODES):
            return (SCL_MODE,)
        raise InvalidInputError(
            f"scl has no modes to restrict: one map drives the whole arm (its one mode is {SCL_MODE!r});"
            f" modes must be ({SCL_MODE!r},) or all of {MODES}, got {modes!r}"
        )

    @classmethod
    def for_scene(
        cls, settings: ControlSettings | None, modes: tuple[str, ...], scene: str | None
    ) -> SCLSystem:
        """SCL with the weights trained for ``scene``'s task (:data:`SCENE_WEIGHTS`)."""
        cls.checked_modes(modes)  # before the weights are read
        if scene not in SCENE_WEIGHTS:
            raise NoWeightsForSceneError(scene)
        return cls(load_task_model(SCENE_WEIGHTS[scene]), settings, modes)

    @classmethod
    def identity_in(cls, scene: str | None) -> dict[str, str]:
        """The weights SCL runs with in ``scene``: their task and digest (SHA-256 of the weights)."""
        if scene not in SCENE_WEIGHTS:
            raise NoWeightsForSceneError(scene)
        return _identity(load_task_model(SCENE_WEIGHTS[scene]))

    @property
    def identity(self) -> dict[str, str]:
        return _identity(self.model)

    @classmethod
    def stated_identity(cls, recorded: Mapping[str, str]) -> dict[str, str]:
        """A recorded identity as this version computes one: without a digest method
        (recorded before it was stated), :data:`DIGEST_METHOD_UNSTATED`'s; a method this
        version does not compute is refused (:class:`UnknownDigestMethodError`)."""
        stated = {DIGEST_METHOD_KEY: DIGEST_METHOD_UNSTATED, **recorded}
        if stated[DIGEST_METHOD_KEY] not in KNOWN_DIGEST_METHODS:
            raise UnknownDigestMethodError(stated[DIGEST_METHOD_KEY])
        return stated

    def step(self, q: np.ndarray, qd: np.ndarray, joystick: JoystickSample, dt: float) -> Command:
        """One control tick: joint positions (7,) [rad] and velocities (7,) [rad/s], a
        joystick sample and the tick length ``dt`` [s] → the command."""
        q = self._begin_tick(q, qd, joystick, dt)
        target = joystick.tilt if joystick.present else (0.0, 0.0)
        self._ramp_tilt(target, dt)
        jacobian = self.tool.jacobian
        # The Jacobian at mid-tick, as the other systems use it (controllers/system.py).
        mid_jacobian = 1.5 * jacobian - 0.5 * self._last_jacobian
        self._last_jacobian = jacobian
        return Command(self._joint_velocity(q, jacobian, mid_jacobian, dt), self.gripper, self.status())

    def _control(self, joystick: JoystickSample, dt: float) -> Motion:
        # The tool-motion hook of the systems that go through the reference and the IK.
        raise NotImplementedError("SCL commands joint velocities (step), never a tool motion")

    def _on_reset(self) -> None:
        self._tilt = (0.0, 0.0)  # the ramped stick (x, y)

    def _joint_velocity(
        self, q: np.ndarray, jacobian: np.ndarray, mid_jacobian: np.ndarray, dt: float
    ) -> np.ndarray:
        """q̇ (7,) [rad/s] for the ramped tilt: the map at its gain, then every limit
        as one uniform scale."""
        x, y = self._tilt
        if x == 0.0 and y == 0.0:
            return STILL_Q.copy()
        q_map = self.model.matrix(q)  # (7, 2)
        gain = self.map_gain(q_map, jacobian)
        if gain == 0.0:
            return STILL_Q.copy()
        qd = gain * (q_map @ np.array([x, y]))
        twist = mid_jacobian @ qd
        qd *= self._cap_scale(norm(twist[:3]), norm(twist[3:]))
        low, high = self.ik.joint_velocity_bounds(q, dt)  # datasheet speeds and ranges
        return qd * scale_into(qd, low, high)

    def map_gain(self, q_map: np.ndarray, jacobian: np.ndarray) -> float:
        """g(s): the scale that makes a unit tilt in Q's fastest direction reach the first
        of the pinch cap, the tool's turn cap and the joints' speeds (0: Q moves nothing).

        For a 2-D tilt a with |a| = 1, the largest pinch speed |J_v Q a| is the
        largest singular value of J_v Q, the largest turn that of J_w Q, and the
        largest speed of joint i the length of Q's row i.
        """
        ratio = max(
            _largest_singular_value(jacobian[:3] @ q_map) / self.settings.linear_speed_m_s,
            _largest_singular_value(jacobian[3:] @ q_map) / self.settings.angular_speed_rad_s,
            float((np.sqrt((q_map * q_map).sum(axis=1)) * INVERSE_SPEED_LIMIT).max()),
        )
        return 0.0 if ratio < MIN_LIMIT_SHARE else 1.0 / ratio

    def _ramp_tilt(self, target: tuple[float, float], dt: float) -> None:
        """Move the ramped tilt toward ``target``, its change limited to the rise rate, or
        to the faster fall rate where the step makes it smaller."""
        (x, y), (tx, ty) = self._tilt, target
        dx, dy = tx - x, ty - y
        change = math.hypot(dx, dy) / dt
        if change <= self._rise_per_s:
            self._tilt = target
            return
        fall = min(1.0, self._fall_per_s / change)
        slowed = (x + fall * dx, y + fall * dy)
        if math.hypot(*slowed) <= math.hypot(x, y):
            self._tilt = slowed
        else:
            rise = self._rise_per_s / change
            self._tilt = (x + rise * dx, y + rise * dy)


def _identity(model: SCLModel) -> dict[str, str]:
    return {"scl_weights": model.task, "scl_weights_sha256": model.digest, DIGEST_METHOD_KEY: DIGEST_METHOD}


def _largest_singular_value(matrix: np.ndarray) -> float:
    """The largest singular value of an (n, 2) matrix, from its 2 x 2 Gram matrix in
    closed form (an SVD costs more, every tick)."""
    (a, b), (_, c) = (matrix.T @ matrix).tolist()
    return math.sqrt(0.5 * (a + c) + math.hypot(0.5 * (a - c), b))
