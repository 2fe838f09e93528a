"""The export's error."""

from __future__ import annotations

from study.errors import StudyError


class ExportError(StudyError, LookupError):
    """A study that cannot be exported (an unknown id: the message lists the studies
    there are), or a stored tick batch that cannot be read (the message names it)."""
