"""A simulated participant at the stick: a task policy's intent, carried out through one
control system's stick and buttons by a person (server/bot/human.py).

Each call of :meth:`Driver.act` is one input sample (the page sends 60 a second):
it takes what the participant sees now (the scene as the view showed it a reaction
time ago, and the mode the page names) and returns the stick and the buttons held.
Besides steering, the participant presses the gripper's button when the policy's
gripper changes, switches mode when the other mode has the work
(server/bot/hands.py), and pauses: around each switch and before each new part of
the task.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import mujoco
import numpy as np

from controllers import JoystickSample
from controllers.policies import Observation, PhasedPolicy
from server.bot.hands import NEUTRAL, Hands, Stick, Tool
from server.bot.human import Hand, Person
from server.teleop import Teleoperation

MIN_MODE_S = 1.0
"""A participant stays at least this long in a mode they switched to [s]: no flicker
between two modes that each have a little to do."""
GRIP_PAUSE_S = 0.15
"""The stick let go before a gripper button is pressed [s]."""


@dataclass(frozen=True)
class _Pause:
    seconds: float


@dataclass(frozen=True)
class _Press:
    button: str
    stick: Stick = NEUTRAL
    """Held while the button is pressed."""


@dataclass(frozen=True)
class _Entered:
    """The mode the participant is in now (after a press, once they have taken it in)."""

    mode: str


Action = _Pause | _Press | _Entered


class Driver:
    """One trial's participant: a policy and the hands of the trial's system."""

    def __init__(self, policy: PhasedPolicy, hands: Hands, person: Person, hand: Hand) -> None:
        self.policy, self.hands, self.person, self.hand = policy, hands, person, hand
        self.mode = hands.modes[0]
        self.gripper = 0.0
        self.phase = ""
        self.switches = 0
        """Mode presses made."""
        self._queue: deque[Action] = deque()
        self._pause_until = 0.0
        self._mode_since = 0.0
        self._last_t = 0.0
        self._last_stick: Stick = NEUTRAL

    def start(self, observation: Observation, tool: Tool, mode: str, gripper: float) -> None:
        """The trial begins: the policy plans from the scene as it is seen now."""
        self.policy.reset(observation.scene)
        self.mode, self.gripper = mode, gripper
        self.hands.entered(mode, tool)
        self._mode_since = self._last_t = observation.t_s
        self.hand.new_movement()

    def act(self, observation: Observation, tool: Tool) -> tuple[Stick, tuple[str, ...]]:
        """The stick and buttons of this sample, from what is seen."""
        t = observation.t_s
        dt, self._last_t = max(0.0, t - self._last_t), t
        if t < self._pause_until:
            return NEUTRAL, ()
        if self._queue:
            return self._next(t, tool)
        command = self.policy.command(observation)
        if command.phase != self.phase:
            first = not self.phase
            self.phase = command.phase
            self.hand.new_movement()
            if not first and self.person.phase_pause_s:
                return self._plan(t, tool, _Pause(self.person.phase_pause_s))
        if command.gripper != self.gripper:
            self.gripper = command.gripper
            return self._plan(t, tool, _Pause(GRIP_PAUSE_S), _Press("close" if command.gripper else "open"))
        if t - self._mode_since >= MIN_MODE_S:
            wanted = self.hands.wanted_mode(self.mode, command, tool)
            if wanted != self.mode:
                return self._plan(t, tool, *self._switch_to(wanted))
            if self.hands.rehome(self.mode, command, tool):
                away, back = self._switch_to(self._other()), self._switch_to(self.mode, leaving=self._other())
                return self._plan(t, tool, *away, *back)
        stick = self.hand.hold(self.hands.stick(self.mode, command, tool), dt)
        self._last_stick = stick
        return stick, ()

    def seen_mode(self, mode: str | None, t_s: float, tool: Tool) -> None:
        """The mode the page names: taken as the participant's own once they have had the
        time to see it (a press of theirs that the server did not take, a trial joined
        again after a resume in another mode)."""
        settled = not self._queue and t_s - self._mode_since >= MIN_MODE_S
        if mode in self.hands.modes and mode != self.mode and settled:
            self.mode, self._mode_since = mode, t_s
            self.hands.entered(mode, tool)

    def _other(self) -> str:
        modes = self.hands.modes
        return modes[(modes.index(self.mode) + 1) % len(modes)]

    def _switch_to(self, mode: str, leaving: str | None = None) -> list[Action]:
        """From ``leaving`` (default: the mode now) to ``mode``: let go, press, take the new
        mode in; but a mode whose stick sets a position (Point and Go's rotation) is left
        with the tilt held through the press, or the tool would go back home first (the
        tutorial says so: the new mode waits for the stick to come back to neutral, so the
        tilt does not carry over)."""
        pause = _Pause(self.person.switch_pause_s)
        if self.hands.holds_position(self.mode if leaving is None else leaving):
            return [_Press("mode", self._last_stick), pause, _Entered(mode)]
        return [pause, _Press("mode"), pause, _Entered(mode)]

    def _plan(self, t: float, tool: Tool, *actions: Action) -> tuple[Stick, tuple[str, ...]]:
        self._queue.extend(actions)
        return self._next(t, tool)

    def _next(self, t: float, tool: Tool) -> tuple[Stick, tuple[str, ...]]:
        while self._queue:
            action = self._queue.popleft()
            if isinstance(action, _Pause):
                self._pause_until = t + action.seconds
                return NEUTRAL, ()
            if isinstance(action, _Press):
                if action.button == "mode":
                    self.switches += 1
                return action.stick, (action.button,)
            self.mode, self._mode_since = action.mode, t
            self.hands.entered(action.mode, tool)
            self.hand.new_movement()
        return NEUTRAL, ()


HELD_WITHIN_M = 0.08
"""A loose thing whose centre is this near the pinch while the gripper is closed on
something is the thing held."""
HOLDING = 0.15
"""The fingers closed further than this share of their travel, and not all the way:
they hold something."""


def tool_of(observation: Observation) -> Tool:
    """The tool as a scene shows it (the scene the policy observes), with the loose
    thing nearest the pinch as the one held while the fingers are closed on one."""
    scene = observation.scene
    model, data = scene.model, scene.data
    pinch = observation.pinch.pos
    held = None
    if HOLDING < scene.gripper_closed_fraction < 1.0 - HOLDING:
        free = mujoco.mjtJoint.mjJNT_FREE
        loose = [
            b
            for b in range(1, model.nbody)
            if model.body_jntnum[b] == 1 and model.jnt_type[model.body_jntadr[b]] == free
        ]
        near = min(loose, key=lambda b: float(np.linalg.norm(data.xpos[b] - pinch)), default=None)
        if near is not None and float(np.linalg.norm(data.xpos[near] - pinch)) < HELD_WITHIN_M:
            held = data.xpos[near].copy()
    return Tool(
        pinch,
        observation.pinch.rot,
        scene.site_pos(scene.robot.wrist_center_site),
        np.array(scene.arm_q),
        held,
        observation.t_s,
    )


SAMPLE_HZ = 60.0
"""Input samples a second, as the trial page sends them."""


def drive_directly(teleop: Teleoperation, driver: Driver, limit_s: float) -> tuple[bool, list[str]]:
    """Drive ``teleop`` (reset already) with ``driver`` on the physics directly, the scene
    itself for its sight, SAMPLE_HZ samples a second, until success or ``limit_s`` of
    simulated time: whether it succeeded, and the buttons pressed, in order. A press is
    one sample's, and the next tick has the stick alone (as the server's input latch)."""
    scene = teleop.scene
    seen = Observation.of(scene)
    driver.start(seen, tool_of(seen), teleop.system.mode, 0.0)
    sample, next_sample_s = JoystickSample(), 0.0
    presses: list[str] = []
    while scene.data.time < limit_s:
        if scene.data.time >= next_sample_s:
            seen = Observation.of(scene)
            stick, buttons = driver.act(seen, tool_of(seen))
            sample = JoystickSample(x=stick[0], y=stick[1], twist=stick[2], buttons=frozenset(buttons))
            presses += buttons
            next_sample_s += 1.0 / SAMPLE_HZ
        tick = teleop.tick(sample)
        if sample.buttons:
            sample = JoystickSample(x=sample.x, y=sample.y, twist=sample.twist)
        if tick.task.success:
            return True, presses
    return False, presses
