"""Trial events may be ``slowed``: wall-clock time a trial's session gave up, fallen more
than MAX_LAG_S behind real time (server/live/loop.py), so that a trial whose simulated
time (its completion time) ran in slow motion can be flagged (trials.csv ``slowed_s``).

Written by hand: the check constraint on ``trial_event.kind`` is replaced by one that
lists the new kind too (on SQLite, in a batch that copies the table). No row changes:
trials recorded before this logged no such event.

Revision ID: 0009
Revises: 0008
Created: 2026-12-23
"""

from __future__ import annotations

from collections.abc import Sequence

from alembic import op

revision: str = "0009"
down_revision: str | None = "0008"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

KINDS_0008 = ("start", "mode_switch", "gripper", "success", "timeout", "interrupted", "view", "view_shown")
"""study.storage.tables.EVENT_KINDS before this (0008 changed no kind; a migration imports
nothing of the application)."""
KINDS_0009 = (*KINDS_0008, "slowed")


def _one_of(kinds: tuple[str, ...]) -> str:
    return "kind IN ({})".format(", ".join(f"'{kind}'" for kind in kinds))


def _check(kinds: tuple[str, ...]) -> None:
    with op.batch_alter_table("trial_event") as batch:
        batch.drop_constraint(op.f("ck_trial_event_kind"), type_="check")
        batch.create_check_constraint(op.f("ck_trial_event_kind"), _one_of(kinds))


def upgrade() -> None:
    _check(KINDS_0009)


def downgrade() -> None:
    """Deletes the slowed events (the older schema has no such kind), then lists the kinds
    before it."""
    op.execute("DELETE FROM trial_event WHERE kind = 'slowed'")
    _check(KINDS_0008)
