"""Text cells a spreadsheet would run as formulas, neutralised (CSV injection).

Excel and LibreOffice take a cell that begins with ``=``, ``+``, ``-`` or ``@`` as a
formula (``=HYPERLINK(...)`` becomes a live link), and one that begins with a tab or a
carriage return the same way after dropping it. OWASP's advice ("CSV Injection"): put
a single quote before such a cell, which makes the spreadsheet show it as text. A text
cell that begins with a quote gets one more, so that every neutralised cell reads back
exactly: drop one leading quote from every text cell that has one (:func:`restored`).

Only text columns are neutralised: a number column's ``-0.5`` is a number, never a
formula. A number typed as free text (a gender of ``-1``) is text, and is
neutralised like any other.
"""

from __future__ import annotations

FORMULA_STARTS = ("=", "+", "-", "@", "\t", "\r")
"""What a formula may begin with in a spreadsheet (OWASP's list)."""
QUOTE = "'"
"""Put before a text cell that begins with one of :data:`FORMULA_STARTS` (or with itself)."""


def neutralised(text: str) -> str:
    """``text`` as a cell no spreadsheet runs: a quote before it where it begins with a
    formula's first character or with a quote; else unchanged."""
    return QUOTE + text if text.startswith((*FORMULA_STARTS, QUOTE)) else text


def restored(text: str) -> str:
    """The text of a neutralised cell (the inverse of :func:`neutralised`)."""
    return text.removeprefix(QUOTE)
