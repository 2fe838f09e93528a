"""Driving a control system on a scene with physics, for tests (the `drive` code path)."""

from __future__ import annotations

import itertools

import numpy as np
import pinocchio as pin
from hypothesis import assume

from controllers import MODES, JoystickSample, make_system
from scenes import make_scene
from scenes.contacts import body_mask, touching
from scenes.robot import JOINT_SPEED_LIMIT_RAD_S
from server.teleop import Teleoperation, Tick

START_OFFSET_RAD = np.deg2rad([20.0, 10.0, 0.0, 10.0, 20.0, 20.0, 0.0])
"""Half-widths of extra start offsets on the arm joints: where the tool starts
(joints 1, 2, 4) and the user study's wrist noise (5, 6); joint 7 already
takes any angle in every scene's noise."""

FREE_SPACE_SCENE = "rotation"
"""Nothing within reach but the table below and a board 0.4 m ahead: the scene
for motions that must not touch anything."""


def make_teleop(system: str, scene: str = FREE_SPACE_SCENE, modes: tuple[str, ...] = MODES) -> Teleoperation:
    return Teleoperation(make_scene(scene), make_system(system, modes=modes, scene=scene))


def start(teleop: Teleoperation, seed: int, offset_fraction: np.ndarray | None = None) -> Tick:
    """Reset to the scene's noisy start (seeded), shifted by ``offset_fraction`` (7,) in
    [-1, 1] of START_OFFSET_RAD, arm at rest; the system is reset there."""
    tick = teleop.reset(seed=seed)
    if offset_fraction is None:
        return tick
    q = teleop.scene.arm_q + np.asarray(offset_fraction) * START_OFFSET_RAD
    teleop.scene.place_arm(q)
    teleop.system.reset(q)
    return teleop.snapshot(teleop.scene.observe())


ACCEL_M_S2 = 1.0
"""The commanded speed grows at this rate: full speed (0.1 m/s) in 0.1 s."""


def expected_travel_m(speed_m_s: float, seconds: float, dt: float = 0.01) -> float:
    """How far a stick held from rest for ``seconds`` moves the pinch at ``speed_m_s``
    [m]: the command ramps up at ACCEL_M_S2, and the robot reaches each tick's
    command by the tick's end, half a tick behind it."""
    return speed_m_s * (seconds - speed_m_s / (2 * ACCEL_M_S2) - dt / 2)


def hold(teleop: Teleoperation, sample: JoystickSample, seconds: float) -> list[Tick]:
    """Hold one joystick sample for ``seconds`` of simulated time; the ticks, in order."""
    return [teleop.tick(sample) for _ in range(round(seconds / teleop.control_dt_s))]


def hold_in_free_space(teleop: Teleoperation, sample: JoystickSample, seconds: float) -> list[Tick]:
    """As :func:`hold`, for properties of motion in free space: an example where the
    robot touches anything (a start that sends the held laser into the table, say)
    is not one, and hypothesis is told to draw another."""
    scene = teleop.scene
    robot = body_mask(scene.model, scene.robot.bodies)
    ticks = []
    for _ in range(round(seconds / teleop.control_dt_s)):
        ticks.append(teleop.tick(sample))
        assume(not touching(scene.model, scene.data, robot, ~robot))
    return ticks


def press(teleop: Teleoperation, button: str) -> Tick:
    """Press and release a button (down for one tick)."""
    return teleop.tick(JoystickSample(buttons=frozenset({button})))


def z_axis(tick: Tick) -> np.ndarray:
    """The tool's pointing axis z1 (3,) from the tick's wxyz quaternion."""
    w, x, y, z = tick.pinch_quat
    return np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])


def pinch_speeds(ticks: list[Tick]) -> np.ndarray:
    """(n - 1,) the pinch's speed over each tick [m/s], as `pointandgo drive` shows it:
    its displacement between successive ticks over the tick's length (10 ms)."""
    path = np.array([tick.pinch_pos for tick in ticks])
    return np.linalg.norm(np.diff(path, axis=0), axis=1) / np.diff([tick.t for tick in ticks])


def tool_speeds(ticks: list[Tick]) -> np.ndarray:
    """(n - 1,) the tool's angular speed over each tick [rad/s]."""
    rots = [pin.Quaternion(*tick.pinch_quat).toRotationMatrix() for tick in ticks]
    turns = [np.linalg.norm(pin.log3(b @ a.T)) for a, b in itertools.pairwise(rots)]
    return np.array(turns) / np.diff([tick.t for tick in ticks])


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Angle between two vectors, in degrees."""
    cosine = float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))
    return float(np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0))))


LIMITED_JOINTS = {1: 2.24, 3: 2.57, 5: 2.09}
"""Index (0-based) to range half-width of the joints with limits: 2, 4 and 6."""


def stopped_at_a_limit(ticks: list[Tick], margin_rad: float = np.deg2rad(6.0)) -> bool:
    """Whether any limited joint came within ``margin_rad`` of its range in these ticks
    (the tool may then stop short of where the stick sends it)."""
    return any(abs(t.q[i]) > half - margin_rad for t in ticks for i, half in LIMITED_JOINTS.items())


def at_a_speed_limit(ticks: list[Tick], dt: float, fraction: float = 0.95) -> bool:
    """Whether any joint moved at ``fraction`` of its datasheet speed limit in these ticks
    (the IK then slows the whole motion down)."""
    speeds = np.abs(np.diff([t.q for t in ticks], axis=0)) / dt
    return bool(np.any(speeds >= fraction * JOINT_SPEED_LIMIT_RAD_S))
