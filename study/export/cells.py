"""CSV text of numpy columns, byte for byte what pandas writes (csv_files.write_csv),
without a Python object per cell: what makes ticks.csv fast.

pandas writes a float column with numpy's ``astype(str)``: the shortest digits that
read back to the same value (float32's own shortest for a float32 column), positional
from 1e-4 up to 1e16 and scientific (``1.5e-07``) outside. Here the digits are found
with float64 arithmetic, for all of a column's values at once: for 1, 2, ... digits,
the nearest decimal with that many digits, kept when it reads back to the value.
Where that arithmetic could be wrong (a decimal halfway between two candidates, one
read back exactly on the midpoint of two floats, a power of two with its unequal
neighbours, more digits than float64 holds exactly) the value is left to numpy's own
formatting, once per distinct value. Cells are built in rows of bytes padded with
zero bytes, which are dropped at the end: no text cell holds a zero byte.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from typing import Any

import numpy as np

from study.export.formulas import neutralised

_POW10 = np.array([10.0**i for i in range(23)])
"""1, 10, ... 1e22: the powers of ten float64 holds exactly."""
_POW10_INT = np.array([10**i for i in range(19)], dtype=np.int64)
_EXTENDED = np.finfo(np.longdouble).nmant >= 63
"""Whether numpy's long double is x87 extended precision (Linux and Windows on x86;
elsewhere it may be float64, and 16- and 17-digit values are left to numpy)."""
_POW10_EXTENDED = np.array([10**i for i in range(28)], dtype=np.longdouble)
"""1 ... 1e27, exact in a 64-bit mantissa (5**27 < 2**64)."""
_NEAREST_POW10_FROM = -340
_NEAREST_POW10 = np.array([float(f"1e{e}") for e in range(_NEAREST_POW10_FROM, 310)])
"""The float64 nearest to 10**e, for e from -340 up."""
_LARGEST_INT = 10**18
_FOUR_DIGITS = np.frombuffer(b"".join(f"{i:04d}".encode() for i in range(10_000)), dtype=np.uint32)
"""The four digits of 0 ... 9999 (leading zeros kept), each as the four bytes of a uint32."""
_ZEROS = np.frombuffer(b"0.0\0-0.0", dtype=np.uint8).reshape(2, 4)
"""The cells of 0.0 and -0.0."""
_BLOCK = 4096
"""Values formatted at a time (their working arrays stay in the processor's cache)."""
_ZERO, _NINE, _DOT, _MINUS, _PLUS, _E = (ord(c) for c in "09.-+e")
_COMMA, _NEWLINE = ord(","), ord("\n")


def float_cells(values: np.ndarray) -> np.ndarray:
    """The cells of a float32 or float64 column, one row of bytes each (zero bytes pad
    them): the value as pandas writes it, an empty cell for NaN."""
    x = np.asarray(values)
    if x.dtype not in (np.float32, np.float64) or x.ndim != 1:
        raise ValueError(f"float cells are made of a 1-D float32 or float64 array, not {x.dtype} {x.shape}")
    if len(x) > _BLOCK:
        blocks = [float_cells(x[first : first + _BLOCK]) for first in range(0, len(x), _BLOCK)]
        width = max(block.shape[1] for block in blocks)
        return np.concatenate([np.pad(block, ((0, 0), (0, width - block.shape[1]))) for block in blocks])
    pieces: list[tuple[np.ndarray, np.ndarray]] = []
    zero = x == 0
    if zero.any():
        rows = np.flatnonzero(zero)
        pieces.append((rows, _ZEROS[np.signbit(x[rows]).astype(np.intp)]))
    rest = np.flatnonzero(np.isfinite(x) & ~zero)
    digits, scale, found = _shortest(x[rest])
    if found.any():
        pieces.append((rest[found], _render_floats(x[rest[found]], digits[found], scale[found])))
    left = np.concatenate([rest[~found], np.flatnonzero(np.isinf(x))])
    if len(left):
        pieces.append((left, _numpy_text(x[left])))
    return _assemble(len(x), pieces)


def int_cells(values: np.ndarray, missing: np.ndarray | None = None) -> np.ndarray:
    """The cells of an integer column (``missing``: where the cell is empty)."""
    v = np.asarray(values, dtype=np.int64)
    present = np.ones(len(v), bool) if missing is None else ~np.asarray(missing, dtype=bool)
    plain = present & (np.abs(v) < _LARGEST_INT) & (v > -_LARGEST_INT)
    pieces: list[tuple[np.ndarray, np.ndarray]] = []
    rows = np.flatnonzero(plain)
    if len(rows):
        magnitude = np.abs(v[rows])
        pieces.append((rows, _render(v[rows] < 0, magnitude, None)))
    big = np.flatnonzero(present & ~plain)
    if len(big):
        pieces.append((big, _text_rows([str(int(n)) for n in v[big]])))
    return _assemble(len(v), pieces)


def bool_cells(values: np.ndarray, missing: np.ndarray | None = None) -> np.ndarray:
    """The cells of a boolean column: 1, 0, or empty where ``missing``."""
    cells = np.where(np.asarray(values, dtype=bool), np.uint8(ord("1")), np.uint8(_ZERO)).astype(np.uint8)
    if missing is not None:
        cells[np.asarray(missing, dtype=bool)] = 0
    return cells.reshape(-1, 1)


def text_cells(values: Sequence[Any] | np.ndarray) -> np.ndarray:
    """The cells of a text column (None: empty), quoted as pandas' csv writer quotes
    them; each distinct value is quoted once."""
    array = np.asarray(values, dtype=object) if not isinstance(values, np.ndarray) else values
    if not len(array):
        return np.zeros((0, 1), np.uint8)
    if array.dtype == object:
        missing = np.equal(array, np.array(None))
        if missing.all():
            return np.zeros((len(array), 0), np.uint8)
        distinct, codes = np.unique(np.where(missing, "", array).astype(str), return_inverse=True)
        texts = [quoted_text(text) for text in distinct.tolist()]
        texts.append("")
        codes = np.where(missing, len(texts) - 1, codes.reshape(-1))
    else:
        distinct, codes = np.unique(array, return_inverse=True)
        texts = [quoted_text(str(text)) for text in distinct.tolist()]
        codes = codes.reshape(-1)
    if any("\0" in text for text in texts):
        raise ValueError("a text cell holds a zero byte")
    return _text_rows(texts)[codes]


def csv_text(columns: Sequence[np.ndarray], prefix: str = "") -> str:
    """Rows of CSV text: each row ``prefix`` then the columns' cells joined by commas."""
    if not columns:
        return ""
    n = len(columns[0])
    comma = np.full((n, 1), _COMMA, np.uint8)
    parts: list[np.ndarray] = []
    if prefix:
        parts.append(np.broadcast_to(np.frombuffer(prefix.encode(), np.uint8), (n, len(prefix.encode()))))
    for number, cells in enumerate(columns):
        if number:
            parts.append(comma)
        parts.append(cells)
    parts.append(np.full((n, 1), _NEWLINE, np.uint8))
    grid = np.concatenate(parts, axis=1).ravel()
    return grid[grid != 0].tobytes().decode()


def quoted_text(text: str) -> str:
    """``text`` as one cell, neutralised as write_csv neutralises a text cell
    (:mod:`study.export.formulas`) and quoted where it needs it as pandas' csv writer
    quotes."""
    out = io.StringIO()
    csv.writer(out, lineterminator="\n").writerow([neutralised(text), ""])
    return out.getvalue()[:-2]


def _text_rows(texts: list[str]) -> np.ndarray:
    """Texts as rows of bytes, padded with zero bytes."""
    encoded = [text.encode() for text in texts]
    width = max((len(b) for b in encoded), default=0)
    if not width:
        return np.zeros((len(texts), 1), np.uint8)
    return np.array(encoded, dtype=f"S{width}").view(np.uint8).reshape(len(texts), width)


def _numpy_text(x: np.ndarray) -> np.ndarray:
    """Cells as numpy formats them (what pandas writes), once per distinct value."""
    distinct, codes = np.unique(x, return_inverse=True)
    return _text_rows(distinct.astype(str).tolist())[codes.reshape(-1)]


def _assemble(n: int, pieces: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    width = max((cells.shape[1] for _, cells in pieces), default=1)
    out = np.zeros((n, width), np.uint8)
    for rows, cells in pieces:
        out[rows, : cells.shape[1]] = cells
    return out


def _shortest(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For finite non-zero ``x``: ``digits``, ``scale`` and ``found``, where found,
    digits · 10**-scale is the decimal numpy writes for the value (its shortest, and
    of those the nearest); elsewhere the arithmetic here cannot tell for sure."""
    m = len(x)
    digits = np.zeros(m, np.int64)
    scale = np.zeros(m, np.int64)
    found = np.zeros(m, bool)
    if not m:
        return digits, scale, found
    ax = np.abs(x.astype(np.float64))
    e10 = np.floor(np.log10(ax)).astype(np.int64)
    e10 -= ax < _NEAREST_POW10[np.clip(e10 - _NEAREST_POW10_FROM, 0, None)]
    e10 += ax >= _NEAREST_POW10[np.clip(e10 + 1 - _NEAREST_POW10_FROM, 0, None)]
    # A power of two is left to numpy: its neighbours are not equally far.
    rows = np.flatnonzero(np.frexp(ax)[0] != 0.5)
    if x.dtype == np.float32:
        # float32 in float64: up to 9 digits, every step exact or one rounding off
        a32 = np.abs(x)
        midpoints = (
            (ax + np.nextafter(a32, np.float32(np.inf)).astype(np.float64)) / 2,
            (ax + np.nextafter(a32, np.float32(0)).astype(np.float64)) / 2,
        )
        _descend(ax, e10, rows, 9, np.float32, midpoints, _POW10, digits, scale, found)
        return _without_trailing_zeros(digits, scale, found)
    # float64: up to 15 digits in float64 (the decimal read back is exact); 16 and 17,
    # and values too near halfway at 15, with x87 extended precision where numpy has it
    longer = _descend(ax, e10, rows, 15, None, None, _POW10, digits, scale, found)
    if _EXTENDED and len(longer):
        wide = ax.astype(np.longdouble)
        midpoints = (
            (wide + np.nextafter(ax, np.inf).astype(np.longdouble)) / 2,
            (wide + np.nextafter(ax, 0.0).astype(np.longdouble)) / 2,
        )
        _descend(wide, e10, longer, 17, np.float64, midpoints, _POW10_EXTENDED, digits, scale, found)
    return _without_trailing_zeros(digits, scale, found)


def _descend(
    ax: np.ndarray,
    e10: np.ndarray,
    rows: np.ndarray,
    most: int,
    narrow: type | None,
    midpoints: tuple[np.ndarray, np.ndarray] | None,
    powers: np.ndarray,
    digits: np.ndarray,
    scale: np.ndarray,
    found: np.ndarray,
) -> np.ndarray:
    """The shortest decimals of ``ax[rows]`` (``narrow``: the precision they read back
    in, None: ax's own; ``midpoints``: halfway to the neighbours in it), from ``most``
    digits down while the nearest decimal with one digit fewer still reads back (if p
    digits do not, p - 1 cannot). A value too near halfway between two candidates, or
    read back exactly on a midpoint, is left undecided. Sets digits, scale and found;
    returns the rows not decided at ``most`` digits."""
    unknown = np.zeros(0, np.int64)
    largest = len(powers) - 1
    for p in range(most, 0, -1):
        if not len(rows):
            break
        k = p - 1 - e10[rows]
        power = powers[np.minimum(np.abs(k), largest)]
        up = k >= 0
        value = ax[rows]
        scaled = np.where(up, value * power, value / power)
        r = np.rint(scaled)
        back = np.where(up, r / power, r * power)
        # scaled is one rounding off value · 10**k: at most scaled · eps / 2 (twice that here)
        floor = np.floor(scaled)
        near_half = np.abs(scaled - floor - 0.5) < scaled * np.finfo(ax.dtype).eps
        unsure = np.abs(k) > largest
        if midpoints is not None:
            unsure |= (back == midpoints[0][rows]) | (back == midpoints[1][rows])
        target = value if narrow is None else value.astype(narrow)
        hit = (back if narrow is None else back.astype(narrow)) == target
        if near_half.any():
            # Too near halfway to tell which candidate is nearer: both are tried; where
            # only one reads back it is the one, where neither does p digits are too few.
            half = np.flatnonzero(near_half & ~unsure)
            both = []
            for candidate in (floor[half], floor[half] + 1):
                again = np.where(up[half], candidate / power[half], candidate * power[half])
                reads = (again if narrow is None else again.astype(narrow)) == target[half]
                if midpoints is not None:
                    unsure[half] |= (again == midpoints[0][rows[half]]) | (again == midpoints[1][rows[half]])
                both.append(reads)
            unsure[half] |= both[0] & both[1]
            hit[half] = both[0] | both[1]
            r[half] = np.where(both[0], floor[half], floor[half] + 1)
        accepted = hit & ~unsure
        if p == most:
            unknown = rows[~accepted]
        done = rows[accepted]
        digits[done] = r[accepted].astype(np.int64)
        scale[done] = k[accepted]
        found[done] = True
        found[rows[unsure]] = False
        rows = done
    return unknown


def _without_trailing_zeros(
    digits: np.ndarray, scale: np.ndarray, found: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    while True:
        zeros = found & (digits % 10 == 0)
        if not zeros.any():
            return digits, scale, found
        digits[zeros] //= 10
        scale[zeros] -= 1


def _render_floats(x: np.ndarray, digits: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Cells of the values digits · 10**-scale (no trailing zero in digits), written
    as numpy writes ``x``: positional from 1e-4 up to 1e16 (float32: 1e6), else
    scientific."""
    ax = np.abs(x.astype(np.float64))
    length = np.searchsorted(_POW10_INT, digits, side="right")
    exponent = length - 1 - scale
    positional = (ax >= 1e-4) & (ax < (1e6 if x.dtype == np.float32 else 1e16))
    whole = np.where(scale <= 0, digits * _POW10_INT[np.minimum(np.maximum(-scale, 0), 18)], 0)
    split = np.minimum(np.maximum(scale, 0), 18)
    whole = np.where(scale > 0, digits // _POW10_INT[split], whole)
    fraction = np.where(scale > 0, digits % _POW10_INT[split], 0)
    fraction_digits = np.where(scale > 0, scale, 1)
    lead = _POW10_INT[length - 1]
    whole = np.where(positional, whole, digits // lead)
    fraction = np.where(positional, fraction, digits % lead)
    fraction_digits = np.where(positional, fraction_digits, length - 1)
    return _render(
        np.signbit(x), whole, (fraction, fraction_digits), np.where(positional, 0, exponent), ~positional
    )


def _render(
    negative: np.ndarray,
    whole: np.ndarray,
    fraction: tuple[np.ndarray, np.ndarray] | None,
    exponent: np.ndarray | None = None,
    scientific: np.ndarray | None = None,
) -> np.ndarray:
    """Rows of bytes: a minus sign where negative, the whole part's digits, then (with
    ``fraction``: its value and number of digits) a point and the fraction's digits,
    then where scientific ``e`` and the signed exponent (at least two digits)."""
    n = len(whole)
    parts = [np.where(negative, np.uint8(_MINUS), np.uint8(0)).astype(np.uint8).reshape(n, 1)]
    parts.append(_digit_columns(whole, np.maximum(_count_digits(whole), 1)))
    if fraction is not None:
        value, count = fraction
        parts.append(np.where(count > 0, np.uint8(_DOT), np.uint8(0)).astype(np.uint8).reshape(n, 1))
        parts.append(_digit_columns(value, count))
    if exponent is not None and scientific is not None and scientific.any():
        parts.append(np.where(scientific, np.uint8(_E), np.uint8(0)).astype(np.uint8).reshape(n, 1))
        sign = np.where(exponent < 0, np.uint8(_MINUS), np.uint8(_PLUS)).astype(np.uint8)
        parts.append(np.where(scientific, sign, np.uint8(0)).astype(np.uint8).reshape(n, 1))
        magnitude = np.abs(exponent)
        count = np.where(scientific, np.maximum(_count_digits(magnitude), 2), 0)
        parts.append(_digit_columns(magnitude, count))
    return np.concatenate(parts, axis=1)


def _count_digits(values: np.ndarray) -> np.ndarray:
    """Decimal digits of non-negative integers (0 has none)."""
    return np.searchsorted(_POW10_INT, values, side="right")


def _digit_columns(values: np.ndarray, count: np.ndarray) -> np.ndarray:
    """The last ``count`` digits of each value (leading zeros kept), as bytes in columns
    (zero bytes before them), four digits at a time from a table."""
    n = len(values)
    width = int(count.max(initial=0))
    if not width:
        return np.zeros((n, 0), np.uint8)
    groups = -(-width // 4)
    quads = np.empty((n, groups), np.int64)
    rest = values
    for g in range(groups - 1, -1, -1):
        above = rest // 10_000
        quads[:, g] = rest - above * 10_000
        rest = above
    digits = _FOUR_DIGITS.take(quads).view(np.uint8).reshape(n, 4 * groups)
    place = np.arange(4 * groups - 1, -1, -1)
    return digits * (place[None, :] < count[:, None])
