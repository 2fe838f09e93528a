"""Cross product and norm of 3-vectors, for the control tick.

numpy's general ``cross`` and ``linalg.norm`` cost 5-10 microseconds each on
3-vectors, most of a control tick's budget; these cost under one.
"""

from __future__ import annotations

import math

import numpy as np


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for 3-vectors."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def norm(a: np.ndarray) -> float:
    """Euclidean length of a 3-vector."""
    return math.sqrt(float(a @ a))
