"""A participant who sees the HUD and not the scene (``pointandgo bot`` without
``--view``): the mode, the gripper's state and the clock, nothing of where the arm or
the objects are. They cannot aim, so they try the stick as someone who cannot see the
screen would: a direction held for a moment, a pause, now and then the mode button or
the gripper's. Their trials end at the time limit (or by chance).

This is the bot as load on everything but the view: the input socket, the physics,
the controllers, the trial log and the recorder take what a real participant's input
makes them do, and the view costs nothing. Each number below is a round figure of a
person's tempo at the stick, not a fit.
"""

from __future__ import annotations

import math

import numpy as np

from server.bot.hands import NEUTRAL, Stick
from server.bot.human import Hand

HOLD_S = (0.6, 2.0)
"""How long one direction is held [s] (drawn uniformly)."""
PAUSE_S = (0.1, 0.5)
"""The stick let go between two directions [s]: each is one of the paper's pauses when
it lasts 0.1 s or more."""
TILT = (0.3, 0.9)
"""How far the stick is pushed (of its range)."""
MODE_PRESS = 0.2
"""The chance that a pause begins with a press of the mode button (the stick let go as
it is pressed): a try of the other mode now and then."""
GRIP_PRESS = 0.05
"""... with a press of the gripper's button."""


class Wander:
    """One trial's sightless participant: each call of :meth:`act` is one input sample."""

    def __init__(self, rng: np.random.Generator, hand: Hand) -> None:
        self.rng, self.hand = rng, hand
        self._stick: Stick = NEUTRAL
        self._until_s = 0.0
        self._pausing = True

    def act(self, now_s: float, dt_s: float, gripper_closed: bool) -> tuple[Stick, tuple[str, ...]]:
        """The stick and the buttons pressed at ``now_s`` [s, any clock that goes on],
        the HUD saying whether the gripper is closed (its button then opens it)."""
        if now_s < self._until_s:
            return (NEUTRAL if self._pausing else self.hand.hold(self._stick, dt_s)), ()
        if self._pausing:  # a pause is over: a new direction
            self._pausing = False
            self._stick = self._direction()
            self.hand.new_movement()
            self._until_s = now_s + float(self.rng.uniform(*HOLD_S))
            return self.hand.hold(self._stick, dt_s), ()
        self._pausing = True  # a direction is over: let go, and maybe press a button
        self._until_s = now_s + float(self.rng.uniform(*PAUSE_S))
        draw = float(self.rng.random())
        grip = "open" if gripper_closed else "close"
        button = "mode" if draw < MODE_PRESS else grip if draw < MODE_PRESS + GRIP_PRESS else None
        if button is None:
            return NEUTRAL, ()
        return NEUTRAL, (button,)

    def _direction(self) -> Stick:
        """A direction of the stick's two tilts or its twist, pushed part way."""
        size = float(self.rng.uniform(*TILT))
        if self.rng.random() < 0.2:  # the twist alone
            return 0.0, 0.0, size * float(self.rng.choice((-1.0, 1.0)))
        heading = float(self.rng.uniform(0.0, 2.0 * math.pi))
        return size * math.cos(heading), size * math.sin(heading), 0.0
