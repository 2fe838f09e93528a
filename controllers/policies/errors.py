"""Errors of the task policies."""

from controllers.errors import UnknownNameError


class UnknownTaskError(UnknownNameError):
    """A task no scripted policy is written for; the message lists those that are."""

    kind, plural = "task", "tasks"
