"""A joystick sample: three axes after dead-zone handling, and the buttons held."""

from __future__ import annotations

import math
from dataclasses import dataclass

from controllers.errors import InvalidInputError

BUTTONS = ("mode", "open", "close")
"""The paper's three joystick buttons: switch mode, open and close the gripper."""
AXES = ("x", "y", "twist")


@dataclass(frozen=True, slots=True)
class JoystickSample:
    """One sample of the 3-axis joystick.

    ``x`` is tilt right (+), ``y`` tilt forward (+, away from the user),
    ``twist`` counter-clockwise seen from above (+); each in [-1, 1].
    ``buttons`` are those held down in this sample; a control system acts
    once on each press (the sample where a button goes down).

    ``present`` is False when no input is arriving (the page or its network
    has stalled): not a stick at rest but nobody at the stick. Every system
    then holds the tool where it is; a neutral stick would instead send
    Point and Go's position-controlled rotation back to where the mode began.
    """

    x: float = 0.0
    y: float = 0.0
    twist: float = 0.0
    buttons: frozenset[str] = frozenset()
    present: bool = True

    def __post_init__(self) -> None:
        for name in AXES:
            value = getattr(self, name)
            if not isinstance(value, int | float) or isinstance(value, bool):
                raise InvalidInputError(f"joystick {name} must be a number, got {value!r}")
            if not math.isfinite(value) or not -1.0 <= value <= 1.0:
                raise InvalidInputError(f"joystick {name} must be finite and in [-1, 1], got {value!r}")
        if not isinstance(self.present, bool):
            raise InvalidInputError(f"joystick present must be True or False, got {self.present!r}")
        unknown = set(self.buttons) - set(BUTTONS)
        if unknown:
            raise InvalidInputError(f"unknown buttons {sorted(unknown)}; valid buttons: {', '.join(BUTTONS)}")

    @property
    def tilt(self) -> tuple[float, float]:
        """The two tilts (x, y) within the unit disc: a deflection of length above 1 (a
        gamepad's stick or a keyboard reports a square, so a full diagonal reads (1, 1))
        is shortened to 1 along its direction. A stick's deflection is its angle from
        upright, and the paper's full deflection is one: so no diagonal goes further
        than a full tilt along an axis (SCL's speed, Point and Go's angle alpha)."""
        length = math.hypot(self.x, self.y)
        return (self.x, self.y) if length <= 1.0 else (self.x / length, self.y / length)

    @property
    def neutral(self) -> bool:
        """True when every axis is at rest (inside the dead zone)."""
        return self.x == 0.0 and self.y == 0.0 and self.twist == 0.0


NEUTRAL = JoystickSample()
