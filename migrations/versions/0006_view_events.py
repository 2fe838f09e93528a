"""Trial events may be ``view``: how the participant's page laid out its two 3D views, at
each change (issue 18).

Written by hand: the check on ``trial_event.kind`` is made again with the new kind
(SQLite cannot alter a check: the batch copies the table). No row changes.

Revision ID: 0006
Revises: 0005
Created: 2026-12-23
"""

from __future__ import annotations

from collections.abc import Sequence

from alembic import op

revision: str = "0006"
down_revision: str | None = "0005"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

BEFORE = ("start", "mode_switch", "gripper", "success", "timeout", "interrupted")
AFTER = (*BEFORE, "view")


def _kinds(kinds: tuple[str, ...]) -> str:
    return "kind IN (" + ", ".join(f"'{kind}'" for kind in kinds) + ")"


def upgrade() -> None:
    with op.batch_alter_table("trial_event") as batch:
        batch.drop_constraint(op.f("ck_trial_event_kind"), type_="check")
        batch.create_check_constraint(op.f("ck_trial_event_kind"), _kinds(AFTER))


def downgrade() -> None:
    """Deletes the ``view`` events (the older code knows no such kind), then the check."""
    op.execute("DELETE FROM trial_event WHERE kind = 'view'")
    with op.batch_alter_table("trial_event") as batch:
        batch.drop_constraint(op.f("ck_trial_event_kind"), type_="check")
        batch.create_check_constraint(op.f("ck_trial_event_kind"), _kinds(BEFORE))
