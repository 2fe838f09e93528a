"""Several app instances on one database: each registers itself (``instance``: its name,
the run, its heartbeat), a trial records the instance that runs it (``trial.instance``),
and one instance asks another to end a trial it runs (``trial_end_request``).

Before this, one server held a database at a time (a lock), and a starting server
interrupted every running trial. Now a starting instance interrupts only its own earlier
trials and those of instances whose heartbeat has expired (server/instances/).

Written by hand: two new tables and one nullable column with its index. The trials
stored before it have no instance (NULL): a running one is left by a server that has
stopped, and the next instance to start interrupts it, as before.

Revision ID: 0010
Revises: 0009
Created: 2026-12-24
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0010"
down_revision: str | None = "0009"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

NAME_MAX = 63
"""study.storage.tables.INSTANCE_NAME_MAX (a migration imports nothing of the application)."""


def upgrade() -> None:
    op.create_table(
        "instance",
        sa.Column("name", sa.String(), nullable=False),
        sa.Column("run", sa.String(), nullable=False),
        sa.Column("key_check", sa.String(), nullable=False),
        sa.Column("started_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("heartbeat_at", sa.DateTime(timezone=True), nullable=False),
        sa.CheckConstraint(f"length(name) BETWEEN 1 AND {NAME_MAX}", name=op.f("ck_instance_name")),
        sa.PrimaryKeyConstraint("name", name=op.f("pk_instance")),
    )
    op.create_table(
        "trial_end_request",
        sa.Column("trial_id", sa.Integer(), nullable=False),
        sa.Column("outcome", sa.String(), nullable=False),
        sa.Column("reason", sa.String(), nullable=False),
        sa.Column("asked_by", sa.String(), nullable=False),
        sa.Column("asked_at", sa.DateTime(timezone=True), nullable=False),
        sa.CheckConstraint(
            "outcome IN ('abandoned', 'interrupted')", name=op.f("ck_trial_end_request_outcome")
        ),
        sa.ForeignKeyConstraint(["trial_id"], ["trial.id"], name=op.f("fk_trial_end_request_trial_id_trial")),
        sa.PrimaryKeyConstraint("trial_id", name=op.f("pk_trial_end_request")),
    )
    with op.batch_alter_table("trial") as batch:
        batch.add_column(sa.Column("instance", sa.String(), nullable=True))
        batch.create_index(batch.f("ix_trial_instance"), ["instance"], unique=False)


def downgrade() -> None:
    """Drops the tables and the column: which instance ran each trial is lost, and a
    pending end request with it (the older code has one server per database)."""
    with op.batch_alter_table("trial") as batch:
        batch.drop_index(batch.f("ix_trial_instance"))
        batch.drop_column("instance")
    op.drop_table("trial_end_request")
    op.drop_table("instance")
