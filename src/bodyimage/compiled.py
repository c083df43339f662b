"""NumPy's element-wise semantics for scalar code compiled with Numba.

Compiled loops that must give the bits of the NumPy code they replaced use these where NumPy's
``maximum`` and ``minimum`` were: NaN propagates, and of two equal values (``-0.0`` and ``0.0``)
the first is returned, as NumPy does.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def maximum(a: float, b: float) -> float:
    """``np.maximum(a, b)`` of two floats."""
    return a if (a >= b or np.isnan(a)) else b


@numba.njit(cache=True, nogil=True)
def minimum(a: float, b: float) -> float:
    """``np.minimum(a, b)`` of two floats."""
    return a if (a <= b or np.isnan(a)) else b
