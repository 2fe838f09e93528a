"""Domain errors of the controllers package."""


class ControllerError(Exception):
    """Base class of every error raised by :mod:`controllers`."""


class UnknownFrameError(ControllerError, KeyError):
    """A frame name the kinematics does not know; the message lists the valid ones."""

    def __init__(self, name: str, valid: tuple[str, ...]) -> None:
        super().__init__(f"unknown frame {name!r}; valid frames: {', '.join(valid)}")

    def __str__(self) -> str:
        return str(self.args[0])


class IKError(ControllerError):
    """An inverse-kinematics problem that did not converge."""
