"""The accounts' errors: each message says what would have been valid."""

from __future__ import annotations

from study.errors import StudyError


class AccountError(StudyError, ValueError):
    """An account that cannot be made or changed: a bad name or password, a name taken,
    an unknown account."""
