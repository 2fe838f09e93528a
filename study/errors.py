"""Domain errors of the study package: each message says what would have been valid."""

from __future__ import annotations

from collections.abc import Iterable


class StudyError(Exception):
    """Base class of every error raised by :mod:`study`."""


class PresetError(StudyError, ValueError):
    """A protocol preset that cannot be used: the message names the file (or the
    preset) and the field, and what that field may hold."""


class UnknownPresetError(PresetError, KeyError):
    """A preset name that is not one of the built-in presets; the message lists them."""

    def __init__(self, name: str, valid: Iterable[str]) -> None:
        self.name = name
        self.valid = tuple(valid)
        super().__init__(f"unknown preset {name!r}; valid presets: {', '.join(self.valid)}")

    def __str__(self) -> str:
        # KeyError would quote the whole message; show it as written.
        return str(self.args[0])


class CounterbalanceError(StudyError, ValueError):
    """Conditions or a slot number the Latin square cannot order."""


class AnswerError(StudyError, ValueError):
    """A questionnaire answer that is missing or not one of the valid values.

    ``item`` is the key of the question (``"mental"``, ``"age"``, ``"order"``);
    ``valid`` says in words what it may hold.
    """

    def __init__(self, item: str, problem: str, valid: str) -> None:
        self.item = item
        self.problem = problem
        self.valid = valid
        super().__init__(f"{item}: {problem}; valid: {valid}")


class PlanError(StudyError, ValueError):
    """A system or task order that does not fit the preset a plan is made from."""


class StepError(StudyError):
    """A step submitted or started out of turn; the message names the current step."""
