"""Trial events may be ``view_shown``: when a trial's 3D view was first shown, and the
wall-clock wait for it since the trial's start (issue 18, item 8). A study trial's clock
starts then, not when its session starts.

Written by hand: the check constraint on ``trial_event.kind`` is replaced by one that
lists the new kind too (on SQLite, in a batch that copies the table). The events there
are kept as they are: trials recorded before this have no such event, their clock
started with their session.

Revision ID: 0007
Revises: 0006
Created: 2026-12-23
"""

from __future__ import annotations

from collections.abc import Sequence

from alembic import op

revision: str = "0007"
down_revision: str | None = "0006"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

KINDS_0006 = ("start", "mode_switch", "gripper", "success", "timeout", "interrupted", "view")
"""study.storage.tables.EVENT_KINDS before this (a migration imports nothing of the application)."""
KINDS_0007 = (*KINDS_0006, "view_shown")


def _one_of(kinds: tuple[str, ...]) -> str:
    return "kind IN ({})".format(", ".join(f"'{kind}'" for kind in kinds))


def _check(kinds: tuple[str, ...]) -> None:
    with op.batch_alter_table("trial_event") as batch:
        batch.drop_constraint(op.f("ck_trial_event_kind"), type_="check")
        batch.create_check_constraint(op.f("ck_trial_event_kind"), _one_of(kinds))


def upgrade() -> None:
    _check(KINDS_0007)


def downgrade() -> None:
    """Deletes the view_shown events (the older schema has no such kind), then lists the
    kinds before it."""
    op.execute("DELETE FROM trial_event WHERE kind = 'view_shown'")
    _check(KINDS_0006)
