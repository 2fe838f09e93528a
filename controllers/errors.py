"""Domain errors of the controllers package."""

from typing import ClassVar


class ControllerError(Exception):
    """Base class of every error raised by :mod:`controllers`."""


class UnknownNameError(ControllerError, KeyError):
    """A name that is not known; the message lists the valid ones."""

    kind: ClassVar[str]
    plural: ClassVar[str]

    def __init__(self, name: str, valid: tuple[str, ...]) -> None:
        super().__init__(f"unknown {self.kind} {name!r}; valid {self.plural}: {', '.join(valid)}")

    def __str__(self) -> str:
        # KeyError would quote the whole message; show it as written.
        return str(self.args[0])


class UnknownFrameError(UnknownNameError):
    kind, plural = "frame", "frames"


class UnknownSystemError(UnknownNameError):
    kind, plural = "control system", "systems"


class IKError(ControllerError):
    """An inverse-kinematics problem that did not converge."""


class InvalidInputError(ControllerError, ValueError):
    """A joystick sample, robot state or setting that is not valid."""
