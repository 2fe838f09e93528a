"""The id of a study, participant or trial in an admin address: a whole number from 1 to
2**31 - 1, the largest the tables' id columns hold on both databases (PostgreSQL's
INTEGER is 4 bytes, signed; SQLite's is 8). A larger one is refused with the other
validation errors (422, saying what is valid) before it reaches the database, which
cannot take it: SQLite cannot bind a number beyond 64 bits (OverflowError), PostgreSQL
refuses one beyond its column ("integer out of range")."""

from __future__ import annotations

from typing import Annotated

from fastapi import Path

MAX_ID = 2**31 - 1
"""The largest id a row can have [PostgreSQL's INTEGER, the id columns' type (migrations/)]."""

RowId = Annotated[int, Path(ge=1, le=MAX_ID, description=f"A row's id: 1 to {MAX_ID}.")]
"""A path parameter that is a row's id."""
