"""The simulated participant as a person: how late they react, how long they pause,
how steady their hand is. Drawn once per participant from their seed.

Each number has its reason; where it comes from the literature of human motor
control rather than from this study, it is a round figure of the usual range, not
a fit:

- A reaction time: what the participant does now follows what they saw this
  long ago. Simple visual reaction times are about 0.2-0.25 s; acting on a 3D
  view of a moving arm is a choice reaction, slower (0.25-0.4 s).
- A pause around each mode switch: the stick let go, the button found and
  pressed, the new mode taken in (the study counts both: mode switches, and pauses,
  which the paper counts as any discontinuity of the input and this project as the
  stick at neutral for at least 0.1 s; the let-go before the press and the look after
  it are one neutral run, so one pause).
- A pause when one part of the task is done and the next begins (the grasp
  closed, the lift done): a look at the scene before going on.
- Stick noise: the hand's drift, a slowly varying error (an
  Ornstein-Uhlenbeck process, correlated over a third of a second), a few
  percent of the deflection held: motor noise grows with the force exerted
  (signal-dependent noise, Harris and Wolpert 1998), so a small correction is
  a steady one and a stick let go is at rest.
- Aim: each movement's direction is off by a few degrees, the same for the whole
  movement, and corrected in the next.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from server.bot.hands import Stick

REACTION_S = (0.25, 0.4)
"""The range of a participant's reaction time [s] (drawn uniformly)."""
SWITCH_PAUSE_S = (0.25, 0.6)
"""The stick at neutral before a mode switch, and again after it [s], each."""
PHASE_PAUSE_S = (0.3, 1.2)
"""A look before the next part of the task [s]."""
NOISE = (0.03, 0.08)
"""The stick noise's size, a fraction of the deflection held."""
NOISE_TIME_S = 0.3
AIM_SD_RAD = math.radians(6.0)
"""The spread of a movement's direction error [rad]."""


@dataclass(frozen=True)
class Person:
    """One participant's numbers (see the module's text)."""

    reaction_s: float
    switch_pause_s: float
    phase_pause_s: float
    noise: float

    @classmethod
    def draw(cls, rng: np.random.Generator) -> Person:
        return cls(
            reaction_s=float(rng.uniform(*REACTION_S)),
            switch_pause_s=float(rng.uniform(*SWITCH_PAUSE_S)),
            phase_pause_s=float(rng.uniform(*PHASE_PAUSE_S)),
            noise=float(rng.uniform(*NOISE)),
        )

    @classmethod
    def steady(cls) -> Person:
        """A participant without delay, noise or pauses: the policy through the stick only."""
        return cls(reaction_s=0.0, switch_pause_s=0.0, phase_pause_s=0.0, noise=0.0)


class Hand:
    """The stick as the person's hand holds it and the page reads it: noise, aim error,
    the dead zone."""

    def __init__(self, person: Person, rng: np.random.Generator, dead_zone: float = 0.0) -> None:
        self.person, self.rng, self.dead_zone = person, rng, dead_zone
        self._drift = np.zeros(3)
        self._aim_rad = 0.0

    def new_movement(self) -> None:
        """A new movement starts (a new mode, a new part of the task): a new aim error."""
        self._aim_rad = float(self.rng.normal(0.0, AIM_SD_RAD)) if self.person.noise else 0.0

    def hold(self, stick: Stick, dt_s: float) -> Stick:
        """What the stick reads when the person means ``stick`` for ``dt_s`` [s]."""
        if stick == (0.0, 0.0, 0.0):
            return stick  # let go: a released stick springs back to neutral
        x, y, twist = stick
        c, s = math.cos(self._aim_rad), math.sin(self._aim_rad)
        x, y = c * x - s * y, s * x + c * y
        x, y, twist = (self._deflection(v) for v in (x, y, twist))
        if self.person.noise:
            decay = math.exp(-dt_s / NOISE_TIME_S)
            kick = self.person.noise * math.sqrt(1.0 - decay * decay)
            self._drift = decay * self._drift + kick * self.rng.normal(size=3)
            held = min(1.0, math.sqrt(x * x + y * y + twist * twist))
            x, y, twist = (v + held * d for v, d in zip((x, y, twist), self._drift.tolist(), strict=True))
        return self._read(x), self._read(y), self._read(twist)

    def _deflection(self, wanted: float) -> float:
        """Where the hand puts the stick for the page to send ``wanted``: past the dead
        zone by the rest of the travel's share (a person who knows the stick)."""
        if wanted == 0.0:
            return 0.0
        return math.copysign(self.dead_zone + (1.0 - self.dead_zone) * min(1.0, abs(wanted)), wanted)

    def _read(self, deflection: float) -> float:
        """What the page sends for a deflection, as it does (web/static/input.js
        applyDeadZone): nothing within the dead zone, the rest rescaled to the whole
        range."""
        magnitude = min(1.0, abs(deflection))
        if magnitude <= self.dead_zone:
            return 0.0
        return round(math.copysign((magnitude - self.dead_zone) / (1.0 - self.dead_zone), deflection), 4)
