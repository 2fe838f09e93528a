"""Counterbalancing: system orders from a balanced Latin square (Williams design).

For n conditions (0-based) the first row is 0, 1, n-1, 2, n-2, 3, …; row r adds r
to every entry (mod n); for odd n the n reversed rows follow, giving 2n orders
(shared/reference/study-instruments.md). Every condition then appears equally
often in each position, and every ordered pair of neighbours equally often.
Participants take the rows in turn: slot k gets row k mod (number of rows).
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import cache

from study.errors import CounterbalanceError


def first_row(n: int) -> tuple[int, ...]:
    """0, 1, n-1, 2, n-2, …: entry j is (j+1)//2 for odd j and n - j/2 for even j > 0."""
    return tuple(0 if j == 0 else (j + 1) // 2 if j % 2 else n - j // 2 for j in range(n))


def williams_square(n: int) -> list[tuple[int, ...]]:
    """The orders of n conditions: n rows for even n, 2n for odd n."""
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise CounterbalanceError(f"a Latin square needs a whole number of conditions >= 1, got {n!r}")
    return list(_rows(n))


@cache
def _rows(n: int) -> tuple[tuple[int, ...], ...]:
    start = first_row(n)
    rows = tuple(tuple((entry + r) % n for entry in start) for r in range(n))
    return rows + tuple(row[::-1] for row in rows) if n % 2 else rows


def order_for_slot(conditions: Sequence[str], slot: int) -> list[str]:
    """The order of ``conditions`` for counterbalancing slot ``slot`` (0, 1, 2, …)."""
    if isinstance(conditions, str) or not conditions or len(set(conditions)) != len(conditions):
        raise CounterbalanceError(f"conditions must be distinct names, at least one; got {conditions!r}")
    if isinstance(slot, bool) or not isinstance(slot, int) or slot < 0:
        raise CounterbalanceError(f"a slot is a whole number >= 0, got {slot!r}")
    rows = _rows(len(conditions))
    return [conditions[i] for i in rows[slot % len(rows)]]
