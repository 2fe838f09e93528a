"""Trials get first_target_entry_s: the rotation task's time of the laser dot's first
entry into the target (issue 17).

Written by hand: one nullable column, a plain ``ALTER TABLE ADD COLUMN`` on both
databases. The trials there keep NULL: their logs are not read here (a migration
imports nothing of the application), and the rotation trials among them can have the
value computed again from their logs with study.metrics.

Revision ID: 0004
Revises: 0003
Created: 2026-12-23
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0004"
down_revision: str | None = "0003"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("trial") as batch:
        batch.add_column(sa.Column("first_target_entry_s", sa.Float(), nullable=True))


def downgrade() -> None:
    """Drops the column: its values go with it (they follow from the trials' logs)."""
    with op.batch_alter_table("trial") as batch:
        batch.drop_column("first_target_entry_s")
