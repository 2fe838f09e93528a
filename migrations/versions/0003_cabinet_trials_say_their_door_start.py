"""The cabinet trials recorded so far say that their door started 10 degrees ajar (issue 17).

The cabinet scene's door now starts closed, as in the paper; its start angle is
the task's option ``start_angle_deg``, whose default is closed (0). A cabinet
trial recorded before ran with the door 10 degrees ajar and recorded no such
option, so its replay would be re-simulated with the door closed: not the
trial's run. This data migration writes what those trials ran with into their
``scene_options`` (``start_angle_deg`` 10.0); a trial that already names a start
is left as it is. Nothing else changes, and no schema.

Downgrade: the code before this migration knows no ``start_angle_deg`` and always
started the door at 10 degrees. A trial whose option is 10 loses the key (that
code replays it right); a cabinet trial with none (recorded closed) gets 0.0, so
that code refuses to replay it instead of re-simulating it ajar.

Written by hand.

Revision ID: 0003
Revises: 0002
Created: 2026-12-23
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0003"
down_revision: str | None = "0002"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

START_OPTION = "start_angle_deg"
AJAR_BEFORE_DEG = 10.0
"""The door's start in every cabinet trial recorded before this migration (the scene's
AJAR_DEG then). Written here, not imported: an old migration must not change with the code."""
CLOSED_DEG = 0.0

trial = sa.table(
    "trial",
    sa.column("id", sa.Integer()),
    sa.column("task", sa.String()),
    sa.column("scene_options", sa.JSON()),
)


def _rewrite(change: Callable[[dict[str, object]], dict[str, object] | None]) -> None:
    """Apply ``change`` to every cabinet trial's options; None leaves a row as it is."""
    connection = op.get_bind()
    rows = connection.execute(sa.select(trial.c.id, trial.c.scene_options).where(trial.c.task == "cabinet"))
    for trial_id, options in rows.all():
        changed = change(dict(options or {}))
        if changed is not None:
            connection.execute(sa.update(trial).where(trial.c.id == trial_id).values(scene_options=changed))


def _started_ajar(options: dict[str, object]) -> dict[str, object] | None:
    return None if START_OPTION in options else {**options, START_OPTION: AJAR_BEFORE_DEG}


def _as_before(options: dict[str, object]) -> dict[str, object] | None:
    if START_OPTION not in options:
        return {**options, START_OPTION: CLOSED_DEG}
    if options[START_OPTION] == AJAR_BEFORE_DEG:
        return {key: value for key, value in options.items() if key != START_OPTION}
    return None


def upgrade() -> None:
    _rewrite(_started_ajar)


def downgrade() -> None:
    _rewrite(_as_before)
