"""Every row of a database, to compare before and after a fuzz: what was added, what
changed (column by column) and what went."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import sqlalchemy as sa
from sqlmodel import SQLModel

import study.storage.tables  # noqa: F401  (every table in the metadata)

VOLATILE = {"instance": {"heartbeat_at"}}
"""Columns that change by themselves, whatever comes in: an instance's heartbeat, written
every few seconds (server/instances/registry.py). Its other columns are compared."""
Row = dict[str, Any]
Snapshot = dict[str, dict[tuple[Any, ...], Row]]
"""Table name -> primary key -> the row's columns."""


def snapshot(engine: sa.Engine) -> Snapshot:
    """Every row of every table of the app's schema."""
    taken: Snapshot = {}
    with engine.connect() as connection:
        for table in SQLModel.metadata.sorted_tables:
            keys = [column.name for column in table.primary_key.columns]
            columns = [column for column in table.columns if column.name not in VOLATILE.get(table.name, ())]
            rows = (dict(row._mapping) for row in connection.execute(sa.select(*columns)))
            taken[table.name] = {tuple(row[key] for key in keys): row for row in rows}
    return taken


@dataclass(frozen=True)
class Change:
    """A row added (``before`` None), changed, or removed (``after`` None)."""

    table: str
    before: Row | None
    after: Row | None

    @property
    def columns(self) -> set[str]:
        """The columns whose value differs (all of them for a row added or removed)."""
        if self.before is None or self.after is None:
            return set((self.before or self.after or {}).keys())
        return {name for name, value in self.after.items() if self.before.get(name) != value}

    @property
    def row(self) -> Row:
        """The row as it is now (as it was, for a row removed)."""
        found = self.after if self.after is not None else self.before
        assert found is not None
        return found


def changes(before: Snapshot, after: Snapshot) -> Iterator[Change]:
    """Every row added, changed or removed from ``before`` to ``after``."""
    for table in sorted(set(before) | set(after)):
        old, new = before.get(table, {}), after.get(table, {})
        for key in sorted(set(old) | set(new), key=repr):
            if old.get(key) != new.get(key):
                yield Change(table, old.get(key), new.get(key))
