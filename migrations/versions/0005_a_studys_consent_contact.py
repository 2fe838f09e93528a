"""Studies get contact: whom their participants write to, as the consent page says it
(issue 18, item 16), set in the admin pages instead of an edited template.

Written by hand: one nullable column, a plain ``ALTER TABLE ADD COLUMN`` on both
databases. The studies there keep NULL: their contact was in a template, if anywhere,
which a migration does not read. Until an experimenter sets it, a study's
participants who have not consented yet see that the study is not open; those who
consented go on.

Revision ID: 0005
Revises: 0004
Created: 2026-12-23
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0005"
down_revision: str | None = "0004"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

CONTACT_MAX = 300
"""study.storage.tables.CONTACT_MAX when this was written (a migration imports nothing of the application)."""


def upgrade() -> None:
    with op.batch_alter_table("study") as batch:
        batch.add_column(sa.Column("contact", sa.String(CONTACT_MAX), nullable=True))


def downgrade() -> None:
    """Drops the column: the contacts set go with it (the audit log keeps each one)."""
    with op.batch_alter_table("study") as batch:
        batch.drop_column("contact")
