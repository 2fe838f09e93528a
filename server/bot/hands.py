"""What a simulated participant has learned each control system's stick to do, and
how they use it to carry out a task policy's intent.

The policy (controllers/policies/) says, every tick, how the tool should move
(the pinch's velocity and the tool's angular velocity, within the caps) and
toward which pose. A :class:`Hands` turns that into what a participant does
with the stick in the system's current mode, and says when the participant
would rather be in the other mode. Each one holds the system's own description
of its stick (controllers/cartesian.py, controllers/point_and_go.py,
controllers/scl/system.py) as a participant learns it in a tutorial, read off
the tool's pose as the 3D view shows it; none asks the server anything.

- Cartesian: translation moves the pinch along the base axes (y forward, x to
  the right, twist up); rotation turns the tool about its own axes. Each is
  inverted exactly, one mode at a time.
- Point and Go, translation: point, then go. The participant sweeps until the
  line the gripper travels along passes through the goal (the sweep turns that
  line about the wrist centre), goes forward or backward along it once it does,
  and moves up or down with the twist.
- Point and Go, rotation (position control): the stick's tilt is where the
  tool turns to, from the orientation it had when the mode began (``home``),
  at most alpha away; a turn further than alpha takes a new home (a switch out
  and back in). The velocity ablation (png-vel) turns at a rate instead.
- SCL: the tilt whose motion, through the learned map at the arm's joints, best
  matches the intended motion.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from controllers import ControlSettings
from controllers.frames import UP, frame2_axes, horizontal_direction, level_theta_align
from controllers.kinematics import Kinematics
from controllers.policies import TaskCommand
from controllers.scl.system import SCLSystem

Stick = tuple[float, float, float]
"""x (right +), y (forward +), twist (counter-clockwise +), each in [-1, 1]."""
NEUTRAL: Stick = (0.0, 0.0, 0.0)

SWITCH_RATIO = 3.0
"""A participant switches mode once the other mode has this many times the work left of
the current one (as shares of full speed): one part of the motion at a time, the larger
part first (this project's reading of how a person uses modes; the paper describes no
strategy)."""
MIN_DEMAND = 0.05
"""Work below this share of full speed is none (1.7 mm from the target, 1 degree)."""
AIMED_RAD = math.radians(15.0)
"""Point and Go: the participant goes forward once the gripper points within this of
the way to go; beyond it they sweep first."""
BACKWARD_RAD = math.radians(150.0)
"""Point and Go: a goal this far or further from where the gripper points (seen from
the wrist centre, about which the sweep turns) is gone to backward (the gripper aimed
straight away from it) rather than turned to. Chosen once per movement: chosen anew
every sample, an aim near this angle flips between turning toward the goal and
turning away from it, a full sweep one way and then the other (cereal's withdraw
stalled so, the box in the cabinet)."""
NEAR_BACKWARD_RAD = math.radians(90.0)
"""Point and Go: a goal nearer than NEAR_M is gone to backward once it is this far or
further from where the gripper points: the smaller sweep of the two, since every
degree of it is a turn the rotation mode must undo (a gripper held straight down
swept 106 degrees round to go 5 mm, and the turn it then undid sent the banana off
its goal again, over and over)."""
NEAR_M = 0.03
"""Point and Go: this close to the target the participant only goes forward or back
along where the gripper points, and sweeps only for a side error of more than
SIDE_M: near the target a turn swings the way to it all over the place."""
SIDE_M = 0.002
REACHED_M = 0.0015
"""Point and Go: a movement's goal this near (level) is reached; so is one within
SIDE_M of the line of travel and this near along it (otherwise a goal 1.5-2 mm to the
side is neither reached nor swept to, and the participant waits for ever: cereal's
carry stalled so)."""
REPLAN_M = 0.05
UNDER_WAY_M = 0.005
"""Point and Go: a movement this far (level) from its goal is under way: the participant
finishes it before turning the tool."""
FULL_SWEEP_RAD = math.radians(25.0)
"""Point and Go: a pointing error this large or larger gets a full sweep (less: in
proportion)."""
LEVEL_ROLL_GAIN = 2.0
"""Roll errors [rad] times this, over the turn cap, is the twist that corrects them."""
AIM_GAIN_PER_S = 3.0
"""The participant's speed toward the target [m/s per m, rad/s per rad] until it reaches
full speed: slower than the policy's own servo (5 per s), because they act on what
they saw a reaction time ago (server/bot/human.py), and a servo as quick as the
policy's overshoots with that delay."""
NUDGE_PER_S = 1.0
"""Point and Go's rotation: the tilt added per second per unit of tilt still off."""
MAX_NUDGE = 0.3
NUDGE_DT_MAX_S = 0.1
TURN_WEIGHT_M = 0.1
"""SCL: a radian of the tool's turn counts as much as this many metres of the pinch's
travel when the best tilt is chosen."""
REHOME_SHARE = 0.7
"""Point and Go's rotation: a turn that needs more than this share of alpha takes a new
home first."""


@dataclass(frozen=True)
class Tool:
    """The tool as the view shows it: pinch (3,) [m], rotation (3, 3) (columns x1 y1
    z1), the wrist centre (3,) [m] and the arm's joints (7,) [rad], base frame."""

    pinch: np.ndarray
    rot: np.ndarray
    wrist_center: np.ndarray
    q: np.ndarray
    held: np.ndarray | None = None
    """Where the thing between the fingers is (its centre (3,) [m]), while they hold one."""
    t_s: float = 0.0
    """When it was seen (the trial's time) [s]."""


class Hands(ABC):
    """A participant's use of one control system's stick."""

    def __init__(self, modes: tuple[str, ...], settings: ControlSettings | None = None) -> None:
        self.modes = modes
        self.settings = settings or ControlSettings()
        self.speed = self.settings.linear_speed_m_s
        self.turn = self.settings.angular_speed_rad_s

    def entered(self, mode: str, tool: Tool) -> None:  # noqa: B027 - optional hook
        """The system is in ``mode`` now, the tool as it is (a switch, or the start)."""

    def wanted_mode(self, mode: str, command: TaskCommand, tool: Tool) -> str:
        """The mode the participant wants to be in for ``command``: the current one
        while it has a good share of the work, else the one that has."""
        if len(self.modes) == 1:
            return mode
        demand = {m: self.demand(m, command, tool) for m in self.modes}
        other = max((m for m in self.modes if m != mode), key=demand.__getitem__)
        if demand[other] >= MIN_DEMAND and demand[other] > SWITCH_RATIO * demand[mode]:
            return other
        return mode

    def demand(self, mode: str, command: TaskCommand, tool: Tool) -> float:
        """How much of the command is ``mode``'s to carry out, as a share of full speed:
        a translation mode's the pinch's, a rotation mode's the turn."""
        velocity, omega = self.wanted(command, tool)
        if mode == "translation":
            return float(np.linalg.norm(velocity)) / self.speed
        return float(np.linalg.norm(omega)) / self.turn

    def wanted(self, command: TaskCommand, tool: Tool) -> tuple[np.ndarray, np.ndarray]:
        """The motion the participant wants [m/s], [rad/s]: toward the policy's target,
        the pinch and the turn each on its own (one mode moves one of them), each up to
        its cap; the policy's own command where it has no target (done)."""
        if command.target is None:
            return command.pinch_velocity, command.angular_velocity
        velocity = AIM_GAIN_PER_S * (command.target.pos - tool.pinch)
        omega = AIM_GAIN_PER_S * np.asarray(pin.log3(command.target.rot @ tool.rot.T))
        return _capped(velocity, self.speed), _capped(omega, self.turn)

    @abstractmethod
    def stick(self, mode: str, command: TaskCommand, tool: Tool) -> Stick:
        """The stick that carries out the mode's part of ``command``."""

    def rehome(self, mode: str, command: TaskCommand, tool: Tool) -> bool:
        """Whether the participant leaves the mode and comes back (a new home)."""
        return False

    def holds_position(self, mode: str) -> bool:
        """Whether the stick sets where the tool is in ``mode`` (not how fast it moves)."""
        return False


def _capped(vector: np.ndarray, cap: float) -> np.ndarray:
    length = float(np.linalg.norm(vector))
    return vector * (cap / length) if length > cap else vector


def _clip(value: float) -> float:
    return float(min(1.0, max(-1.0, value)))


def _roll_error(command: TaskCommand, tool: Tool) -> float:
    """The target's roll about the pointing axis z1 from the tool's [rad]."""
    if command.target is None:
        return 0.0
    return float(np.asarray(pin.log3(command.target.rot @ tool.rot.T)) @ tool.rot[:, 2])


class CartesianHands(Hands):
    def stick(self, mode: str, command: TaskCommand, tool: Tool) -> Stick:
        velocity, omega = self.wanted(command, tool)
        if mode == "translation":
            vx, vy, vz = (velocity / self.speed).tolist()
            return _clip(-vy), _clip(vx), _clip(vz)
        x1, y1, z1 = tool.rot.T
        omega = omega / self.turn
        return _clip(omega @ y1), _clip(omega @ x1), _clip(omega @ z1)


class PointAndGoHands(Hands):
    """Point and Go, rotation under position control (``velocity`` False) or velocity
    control (the png-vel ablation)."""

    def __init__(
        self, modes: tuple[str, ...], settings: ControlSettings | None = None, *, velocity: bool = False
    ) -> None:
        super().__init__(modes, settings)
        self.velocity = velocity
        self._home: np.ndarray | None = None
        self._z3 = np.array([1.0, 0.0, 0.0])
        self._last_rot: np.ndarray | None = None
        self._x2: np.ndarray | None = None
        self._x2_seen: tuple[np.ndarray, float] | None = None
        """png-vel: frame 2's x2 (3,) as last taken, and the tool's rotation and the time then."""
        self._roll_rate = 0.0
        """png-vel: the roll about z1 [rad/s] the last twist asked for."""
        self._goal: np.ndarray | None = None
        self._backward: bool | None = None
        """Whether this movement goes backward (None: not chosen yet)."""
        self._nudge, self._nudged_at = np.zeros(2), 0.0

    def entered(self, mode: str, tool: Tool) -> None:
        self._track_z3(tool.rot)
        self._goal, self._backward = None, None
        self._roll_rate = 0.0
        self._nudge, self._nudged_at = np.zeros(2), tool.t_s
        if mode == "rotation":
            self._home = tool.rot

    def wanted_mode(self, mode: str, command: TaskCommand, tool: Tool) -> str:
        """As any system's, but a movement begun in translation (aimed, then gone) is
        finished before the participant turns the tool: its aim turned the tool."""
        goal = self._goal
        under_way = goal is not None and float(np.linalg.norm((goal - tool.pinch)[:2])) >= UNDER_WAY_M
        if mode == "translation" and under_way:
            return mode
        return super().wanted_mode(mode, command, tool)

    def demand(self, mode: str, command: TaskCommand, tool: Tool) -> float:
        """As any system's, but under position control not capped at full speed: the
        work left in proportion to the error however large, so that the larger part
        goes first. Capped, a turn of any size weighs no more than 3 cm of travel, and
        the cabinet's pull (which turns the tool with the door) went on pulling while
        the turn left grew to 90 degrees and the arm locked."""
        if command.target is None:
            return super().demand(mode, command, tool)
        if mode == "translation":
            way = _as_turned(command, tool) - tool.pinch
            work = AIM_GAIN_PER_S * float(np.linalg.norm(way)) / self.speed
            return min(1.0, work) if self.velocity else work
        if self.velocity:
            return super().demand(mode, command, tool)
        angle = float(np.linalg.norm(pin.log3(command.target.rot @ tool.rot.T)))
        return angle * self.settings.orientation_gain_per_s / self.turn

    def stick(self, mode: str, command: TaskCommand, tool: Tool) -> Stick:
        self._track_z3(tool.rot)
        if mode == "translation":
            return self._point_and_go(command, tool)
        if self.velocity:
            x2, y2 = self._level_axes(tool)
            omega = self.wanted(command, tool)[1] / self.turn
            twist = self._twist(command, tool)
            self._roll_rate = -self.turn * twist
            return _clip(-(omega @ y2)), _clip(omega @ x2), twist
        return self._toward_goal(command, tool)

    def holds_position(self, mode: str) -> bool:
        return mode == "rotation" and not self.velocity

    def rehome(self, mode: str, command: TaskCommand, tool: Tool) -> bool:
        if mode != "rotation" or self.velocity or command.target is None or self._home is None:
            return False
        x, y = self._tilt_to(command.target.rot)
        reached = float(np.linalg.norm(pin.log3(tool.rot @ self._home.T)))
        return math.hypot(x, y) > 1.0 and reached > REHOME_SHARE * self.settings.alpha_rad

    def _point_and_go(self, command: TaskCommand, tool: Tool) -> Stick:
        if command.target is None:
            return NEUTRAL
        target = _as_turned(command, tool)
        goal = self._goal_for(target, tool.pinch)
        offset = goal - tool.pinch
        twist = _clip(AIM_GAIN_PER_S * float(target[2] - tool.pinch[2]) / self.speed)
        way = np.array([offset[0], offset[1], 0.0])
        distance = float(np.linalg.norm(way))
        if distance < REACHED_M:
            return 0.0, 0.0, twist
        along = float(way @ self._z3)
        forward = _clip(AIM_GAIN_PER_S * along / self.speed)
        if distance < NEAR_M and float(np.linalg.norm(way - along * self._z3)) < SIDE_M:
            if abs(along) < REACHED_M:  # on the line, and there: the movement is done
                self._goal = None
            return 0.0, forward, twist
        error = self._aim_error(goal, tool, BACKWARD_RAD if distance >= NEAR_M else NEAR_BACKWARD_RAD)
        sweep = _clip(-error / FULL_SWEEP_RAD)  # right tilt turns clockwise (-z)
        return sweep, forward if abs(error) < AIMED_RAD else 0.0, twist

    def _goal_for(self, target: np.ndarray, pinch: np.ndarray) -> np.ndarray:
        """Where this movement goes, level: the target as it was when the movement began. A
        sweep turns whatever the gripper holds about the pinch, and with it a target
        placed from the held thing (the banana over the bowl); chased, it runs round
        in circles. A new movement begins once this one's goal is reached, or when the
        target has moved by more than REPLAN_M (a new part of the task)."""
        goal = self._goal
        if (
            goal is None
            or float(np.linalg.norm((target - goal)[:2])) > REPLAN_M
            or float(np.linalg.norm((goal - pinch)[:2])) < REACHED_M
        ):
            goal = self._goal = target.copy()
            self._backward = None
        return goal

    def _aim_error(self, goal: np.ndarray, tool: Tool, backward_rad: float) -> float:
        """The sweep [rad] (counter-clockwise +) that puts ``goal`` on the line the pinch
        travels along (through the pinch, along z3), forward, or behind if it is
        ``backward_rad`` or more from z3.

        The sweep turns the tool about the vertical through the wrist centre (the
        tutorial says so, and the view shows it): it turns that line about the wrist
        centre, and the line passes through the goal once the angle from z3 to the way
        from the wrist centre to the goal has the sine of the pinch's own offset from
        the wrist centre's line over that way's length. Aimed from the pinch instead, a
        sweep swings the pinch across the way as it turns it, and to a goal behind the
        pinch but ahead of the wrist centre (cereal's withdraw, the cabinet's pull) the
        sweep that should turn the way onto the line turns it further off, ever
        faster."""
        to_goal = (goal - tool.wrist_center) * np.array([1.0, 1.0, 0.0])
        length = float(np.linalg.norm(to_goal))
        if length < REACHED_M:
            return 0.0
        reach = (tool.pinch - tool.wrist_center) * np.array([1.0, 1.0, 0.0])
        off_line = float(np.cross(self._z3, reach) @ UP)  # the pinch left of the wrist centre's line
        lean = math.asin(_clip(off_line / length))
        error = _signed_angle(self._z3, to_goal) - lean
        if self._backward is None:
            self._backward = abs(error) > backward_rad
        if self._backward:  # aim the gripper straight away from the goal
            error = math.remainder(error + 2.0 * lean - math.pi, 2.0 * math.pi)
        return error

    def _track_z3(self, rot: np.ndarray) -> None:
        """Where the gripper goes forward: where it points, level; while it points
        straight down or up, where it went last, turned as the tool has turned since
        (as the system itself keeps it)."""
        z3 = horizontal_direction(rot[:, 2], self.settings.vertical_cos)
        if z3 is None and self._last_rot is not None:
            z3 = horizontal_direction((rot @ self._last_rot.T) @ self._z3, 1e-9)
        if z3 is not None:
            self._z3 = z3
        self._last_rot = rot

    def _level_axes(self, tool: Tool) -> tuple[np.ndarray, np.ndarray]:
        """x2 and y2 (3,) of frame 2 as the participant takes them: x2 level and square to
        z1, y2 = z1 x x2; of the two level x2 the one nearer the x2 seen a sample ago,
        and while z1 is vertical (every x2 level) that one itself. That x2 is turned as
        the tool has turned since, less the roll the participant's own twist made (the
        tutorial: the twist rolls the gripper, frame 2 staying level). The joint-7
        controller keeps x2 level without a jump; the level x2 with y2 up instead (the
        system's choice at the start) flips whenever z1 leans past vertical, or leans
        the least bit the other way while vertical, and the gripper, held from above,
        was pitched away from its goal so (the banana dropped on its way into the bowl)."""
        rot = tool.rot
        x2 = self._x2
        if x2 is None or self._x2_seen is None:
            x2 = frame2_axes(rot, level_theta_align(rot))[0]
        else:
            seen_rot, seen_s = self._x2_seen
            unrolled = pin.exp3(-self._roll_rate * (tool.t_s - seen_s) * rot[:, 2])
            x2 = unrolled @ (rot @ seen_rot.T) @ x2
        level = np.cross(UP, rot[:, 2])
        length = float(np.linalg.norm(level))
        if length > self.settings.vertical_cos:
            x2 = math.copysign(1.0, float(level @ x2)) * level / length
        self._x2, self._x2_seen = x2, (rot, tool.t_s)
        return x2, np.cross(rot[:, 2], x2)

    def _tilt_to(self, goal: np.ndarray) -> tuple[float, float]:
        """The tilt (x, y) whose goal is ``goal``'s pointing axis, from home."""
        assert self._home is not None
        x2, y2 = frame2_axes(self._home, level_theta_align(self._home))
        turn = np.asarray(pin.log3(goal @ self._home.T))
        alpha = self.settings.alpha_rad
        return -float(turn @ y2) / alpha, float(turn @ x2) / alpha

    def _toward_goal(self, command: TaskCommand, tool: Tool) -> Stick:
        """The tilt that sets the goal on the target, nudged by what is still off: a
        hand's tilt is never quite the one meant (noise, aim, a shorter push), and the
        participant, watching the tool settle off the target, pushes a little further
        toward it until it is there (an integral of the error seen)."""
        if command.target is None or self._home is None:
            return NEUTRAL
        x, y = self._tilt_to(command.target.rot)
        seen_x, seen_y = self._tilt_to(tool.rot)
        dt = min(NUDGE_DT_MAX_S, max(0.0, tool.t_s - self._nudged_at))
        self._nudged_at = tool.t_s
        self._nudge += NUDGE_PER_S * dt * np.array([x - seen_x, y - seen_y])
        self._nudge = np.clip(self._nudge, -MAX_NUDGE, MAX_NUDGE)
        x, y = x + float(self._nudge[0]), y + float(self._nudge[1])
        length = math.hypot(x, y)
        if length > 1.0:
            x, y = x / length, y / length
        return x, y, self._twist(command, tool)

    def _twist(self, command: TaskCommand, tool: Tool) -> float:
        """theta_align rises with counter-clockwise twist, and joint 7 keeps x2 (turned
        from x1 by theta_align) level: the gripper rolls the other way."""
        return _clip(-LEVEL_ROLL_GAIN * _roll_error(command, tool) / self.turn)


class SCLHands(Hands):
    """The tilt that best matches the intended joint motion through the task's map."""

    def __init__(self, task: str, settings: ControlSettings | None = None) -> None:
        super().__init__(("scl",), settings)
        self.system = SCLSystem.for_scene(self.settings, ("scl",), task)
        self.kinematics = Kinematics()

    def stick(self, mode: str, command: TaskCommand, tool: Tool) -> Stick:
        self.kinematics.update(tool.q)
        jacobian = self.kinematics.jacobian("pinch")
        q_map = self.system.model.matrix(tool.q)
        gain = self.system.map_gain(q_map, jacobian)
        if gain == 0.0:
            return NEUTRAL
        # the tilt whose joint motion is nearest the intended one, in the metric of the
        # tool's motion: the pinch's metres against the turn's radians weighted by
        # TURN_WEIGHT_M (what a participant watches is mostly where the fingers go)
        weights = np.array([1.0, 1.0, 1.0, TURN_WEIGHT_M, TURN_WEIGHT_M, TURN_WEIGHT_M])
        wanted = weights * np.concatenate(self.wanted(command, tool))
        moves = weights[:, None] * (jacobian @ (gain * q_map))  # (6, 2): each tilt's tool motion
        tilt, *_ = np.linalg.lstsq(moves, wanted, rcond=None)
        length = float(np.linalg.norm(tilt))
        if length > 1.0:
            tilt /= length
        return float(tilt[0]), float(tilt[1]), 0.0


def _as_turned(command: TaskCommand, tool: Tool) -> np.ndarray:
    """Where the pinch goes for ``command``'s target once the tool is turned as the
    target is. Point and Go's sweep turns the tool, and what it holds, about the
    vertical: a target placed from the held thing (the banana's centre over the
    bowl) moves with every sweep, and its place at the end is where the held thing
    will be once the tool's turn is set right. (The target itself, if nothing is
    held.)"""
    assert command.target is not None
    if tool.held is None:
        return command.target.pos
    offset = tool.held - tool.pinch
    return command.target.pos + offset - command.target.rot @ tool.rot.T @ offset


def _signed_angle(frm: np.ndarray, to: np.ndarray) -> float:
    """The angle [rad] about the vertical from ``frm`` to ``to`` (counter-clockwise +)."""
    return float(math.atan2(float(np.cross(frm, to) @ UP), float(frm @ to)))


def hands_for(
    system: str, modes: tuple[str, ...], task: str, settings: ControlSettings | None = None
) -> Hands:
    """The hands of a system by its name, as the participant has come to know it."""
    if system == "cartesian":
        return CartesianHands(modes, settings)
    if system in ("png", "png-vel"):
        return PointAndGoHands(modes, settings, velocity=system == "png-vel")
    if system == "scl":
        return SCLHands(task, settings)
    raise ValueError(f"no hands for the system {system!r}")
