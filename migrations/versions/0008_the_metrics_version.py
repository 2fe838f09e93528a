"""Trials get metrics_version: which of study.metrics' definitions their stored metrics
were counted with. Version 2 leaves stalls (ticks with no input present) out of the
pause count; version 1, before it, counted a stall as a neutral stick, so a page or a
connection that stalled for longer than the pause threshold while the stick was held
added a pause that was not the participant's.

Written by hand: one nullable column, a plain ``ALTER TABLE ADD COLUMN`` on both
databases, then the trials there that have metrics are marked version 1 (those without
stay NULL). Their metrics are not counted again here (a migration imports nothing of
the application); their logs hold ``present``, so study.metrics can count them again.

Revision ID: 0008
Revises: 0007
Created: 2026-12-23
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0008"
down_revision: str | None = "0007"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

BEFORE_STALLS = 1
"""The metrics' version before this revision: stalls counted as neutral in the pauses."""


def upgrade() -> None:
    with op.batch_alter_table("trial") as batch:
        batch.add_column(sa.Column("metrics_version", sa.Integer(), nullable=True))
    op.execute(f"UPDATE trial SET metrics_version = {BEFORE_STALLS} WHERE pauses IS NOT NULL")


def downgrade() -> None:
    """Drops the column: which definition counted each trial's metrics is lost with it."""
    with op.batch_alter_table("trial") as batch:
        batch.drop_column("metrics_version")
