"""Cross product and norm of 3-vectors, for the control tick.

numpy's general ``cross`` and ``linalg.norm`` cost 5-10 microseconds each on
3-vectors, most of a control tick's budget; done on Python floats these cost
a few hundred nanoseconds.
"""

from __future__ import annotations

import math

import numpy as np


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for 3-vectors."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def norm(a: np.ndarray) -> float:
    """Euclidean length of a 3-vector."""
    x, y, z = a.tolist()
    return math.sqrt(x * x + y * y + z * z)
