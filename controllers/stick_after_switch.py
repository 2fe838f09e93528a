"""The stick after a mode switch: ignored until it has been back at neutral once.

This rule is this project's choice, not the paper's: the paper says nothing of a
stick held through a switch (docs/study.md, "Where the paper is silent"). What makes
it needed comes from the paper's position-controlled rotation ("exiting rotation mode
sets the new orientation"; a stick let go turns the tool back home): a participant
keeps a tip made in Point and Go's rotation mode only by pressing mode while still
holding the tilt. The held tilt was meant for the mode before; taken by the new
mode at once, it drove translation and the gripper jumped about 5 cm (issue
18). So after every switch the new mode ignores the stick until it has been
back at neutral (inside the dead zone: every axis 0) once. An ignored stick
commands no motion: the tool holds where it is, as it does when nobody is at
the stick, in position-controlled rotation too (where a neutral stick turns
the tool back home). Presses still count while the stick is held, a second
mode press included: the mode it brings waits for neutral in turn.

What a system does here is part of its identity (``ControlSystem.identity``), so a
trial records it and its replay runs it as it ran: a trial recorded before issue
18 names nothing, and ran with :data:`TAKEN_AT_ONCE`.
"""

from __future__ import annotations

from collections.abc import Mapping

from controllers.errors import ControllerError
from controllers.joystick import JoystickSample

STICK_AFTER_SWITCH = "stick_after_switch"
"""The identity's key that names what a mode does with a stick held through the switch into it."""
WAITS_FOR_NEUTRAL = "waits-for-neutral"
"""Since issue 18: the new mode ignores the stick until it has been back at neutral once."""
TAKEN_AT_ONCE = "taken-at-once"
"""Before issue 18: the new mode took the held stick at once. What a trial whose identity
names nothing (recorded before issue 18) ran with."""
BEHAVIOURS = (WAITS_FOR_NEUTRAL, TAKEN_AT_ONCE)


class UnknownStickBehaviourError(ControllerError, ValueError):
    """A recorded identity whose stick after a switch this version cannot run."""

    def __init__(self, behaviour: str) -> None:
        super().__init__(
            f"its stick after a mode switch is {behaviour!r}, which this version cannot run"
            f" (it runs {', '.join(BEHAVIOURS)})"
        )


def stated_behaviour(recorded: Mapping[str, str]) -> str:
    """The stick after a switch that a recorded identity names (:data:`TAKEN_AT_ONCE` when
    it names none: recorded before issue 18); UnknownStickBehaviourError for one this
    version cannot run."""
    behaviour = recorded.get(STICK_AFTER_SWITCH, TAKEN_AT_ONCE)
    if behaviour not in BEHAVIOURS:
        raise UnknownStickBehaviourError(behaviour)
    return behaviour


class StickGate:
    """Whether a system takes this tick's stick: someone is at it, and since the last mode
    switch it has been back at neutral (with :data:`WAITS_FOR_NEUTRAL`)."""

    def __init__(self, behaviour: str = WAITS_FOR_NEUTRAL) -> None:
        if behaviour not in BEHAVIOURS:
            raise UnknownStickBehaviourError(behaviour)
        self.behaviour = behaviour
        self.waiting = False
        """True from a mode switch until the stick is back at neutral."""

    def switched(self) -> None:
        """A mode switch: the stick held now belongs to the mode before."""
        self.waiting = self.behaviour == WAITS_FOR_NEUTRAL

    def takes(self, joystick: JoystickSample) -> bool:
        """Whether ``joystick`` commands this tick (a neutral sample ends the wait and is
        taken; one with nobody at the stick neither is taken nor ends it)."""
        if not joystick.present:
            return False
        if self.waiting and joystick.neutral:
            self.waiting = False
        return not self.waiting
