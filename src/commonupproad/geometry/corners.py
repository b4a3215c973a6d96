"""Vehicle rectangle corners as a numba kernel."""
from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def vehicle_corners(xs, ys, thetas, length, width):
    """Corners (N, 4, 2) of rectangles centred at (x, y) with heading theta.

    Order: rear-right, front-right, front-left, rear-left (counter-clockwise).
    """
    n = xs.shape[0]
    out = np.empty((n, 4, 2))
    hl = 0.5 * length
    hw = 0.5 * width
    for i in range(n):
        c = math.cos(thetas[i])
        s = math.sin(thetas[i])
        for k in range(4):
            lx = -hl if (k == 0 or k == 3) else hl
            ly = -hw if (k == 0 or k == 1) else hw
            out[i, k, 0] = xs[i] + c * lx - s * ly
            out[i, k, 1] = ys[i] + s * lx + c * ly
    return out
