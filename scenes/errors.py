"""Domain errors of the scenes package."""


class SceneError(Exception):
    """Base class of every error raised by :mod:`scenes`."""


class UnknownSceneError(SceneError, KeyError):
    """A scene name that is not in the registry; the message lists the valid ones."""

    def __init__(self, name: str, valid: list[str]) -> None:
        self.name = name
        self.valid = valid
        super().__init__(f"unknown scene {name!r}; valid scenes: {', '.join(valid)}")

    def __str__(self) -> str:
        # KeyError would quote the whole message; show it as written.
        return str(self.args[0])


class TaskOptionError(SceneError, ValueError):
    """A task option (a rotation target, a goalpost position, ...) that is not valid."""
