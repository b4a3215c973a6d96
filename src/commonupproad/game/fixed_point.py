"""Fixed-point state representation: every game state is a vector of integers.

A real value ``r`` with resolution ``q`` is stored as ``floor(r / q + 0.5)``
(round half up), and read back as ``n * q``.  Equal integer states merge,
which makes the state space deterministic and hashable, and exactly
representable in an exported UPPAAL model.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def quantize(states, resolution):
    """Round (N, D) real states to integers, column j at ``resolution[j]``."""
    n, d = states.shape
    out = np.empty((n, d), dtype=np.int64)
    for i in range(n):
        for j in range(d):
            out[i, j] = np.int64(math.floor(states[i, j] / resolution[j] + 0.5))
    return out


@njit(cache=True)
def dequantize(qstates, resolution):
    n, d = qstates.shape
    out = np.empty((n, d))
    for i in range(n):
        for j in range(d):
            out[i, j] = qstates[i, j] * resolution[j]
    return out


def quantize_reference(states, resolution) -> np.ndarray:
    """Plain-Python reference for ``quantize``."""
    return np.array(
        [[int(math.floor(v / r + 0.5)) for v, r in zip(row, resolution)] for row in np.atleast_2d(states)],
        dtype=np.int64,
    )
