"""The paper's unicycle model as numba kernels.

State ``[x, y, theta, v]``, input ``[a, omega]`` held constant over a step:
``x' = v cos(theta)``, ``y' = v sin(theta)``, ``v' = a``, ``theta' = omega``.
The ODE has a closed-form solution, used here (no integration error).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Below this |omega * t| the integrals are summed as a power series (no cancellation).
SERIES_LIMIT = 0.1
SERIES_TERMS = 10

X, Y, THETA, V = 0, 1, 2, 3


@njit(cache=True)
def _moments(omega, t):
    """I1 = int_0^t e^{i omega s} ds and I2 = int_0^t s e^{i omega s} ds."""
    wt = omega * t
    if abs(wt) >= SERIES_LIMIT:
        e = complex(math.cos(wt), math.sin(wt))
        iw = complex(0.0, omega)
        i1 = (e - 1.0) / iw
        i2 = t * e / iw - (e - 1.0) / (iw * iw)
        return i1, i2
    i1 = complex(0.0, 0.0)
    i2 = complex(0.0, 0.0)
    term = complex(1.0, 0.0)  # (i omega t)^n / n!
    for n in range(SERIES_TERMS):
        i1 += term * t / (n + 1)
        i2 += term * t * t / (n + 2)
        term = term * complex(0.0, wt) / (n + 1)
    return i1, i2


@njit(cache=True)
def unicycle_flow(x, y, theta, v, a, omega, t):
    """Exact state after time ``t`` from ``(x, y, theta, v)`` under ``(a, omega)``.

    ``x + i y`` advances by ``e^{i theta} (v I1 + a I2)`` with the moments of
    ``_moments``; closed form for large ``|omega t|``, a power series for small.
    """
    i1, i2 = _moments(omega, t)
    d = complex(math.cos(theta), math.sin(theta)) * (v * i1 + a * i2)
    return x + d.real, y + d.imag, theta + omega * t, v + a * t


@njit(cache=True)
def unicycle_step(states, accelerations, yaw_rates, period):
    """Advance every state (N, 4) by ``period`` under its own input; returns a new (N, 4) array."""
    n = states.shape[0]
    out = np.empty((n, 4))
    for i in range(n):
        x1, y1, th1, v1 = unicycle_flow(
            states[i, 0], states[i, 1], states[i, 2], states[i, 3], accelerations[i], yaw_rates[i], period
        )
        out[i, 0] = x1
        out[i, 1] = y1
        out[i, 2] = th1
        out[i, 3] = v1
    return out


@njit(cache=True)
def unicycle_successors(state, accelerations, yaw_rates, period):
    """All successors (A, 4) of one state, one per action ``(accelerations[k], yaw_rates[k])``."""
    n = accelerations.shape[0]
    out = np.empty((n, 4))
    for k in range(n):
        x1, y1, th1, v1 = unicycle_flow(state[0], state[1], state[2], state[3], accelerations[k], yaw_rates[k], period)
        out[k, 0] = x1
        out[k, 1] = y1
        out[k, 2] = th1
        out[k, 3] = v1
    return out


@njit(cache=True)
def unicycle_samples(state, a, omega, dt, n):
    """States at ``dt, 2 dt, ..., n dt`` from ``state`` under ``(a, omega)``: shape (n, 4)."""
    out = np.empty((n, 4))
    for j in range(n):
        x1, y1, th1, v1 = unicycle_flow(state[0], state[1], state[2], state[3], a, omega, (j + 1) * dt)
        out[j, 0] = x1
        out[j, 1] = y1
        out[j, 2] = th1
        out[j, 3] = v1
    return out


def unicycle_rk4_reference(state, a: float, omega: float, t: float, substeps: int = 2000) -> np.ndarray:
    """Plain-Python RK4 integration of the same ODE (test reference)."""
    s = np.array(state, dtype=float)

    def f(z):
        return np.array([z[3] * math.cos(z[2]), z[3] * math.sin(z[2]), omega, a])

    h = t / substeps
    for _ in range(substeps):
        k1 = f(s)
        k2 = f(s + 0.5 * h * k1)
        k3 = f(s + 0.5 * h * k2)
        k4 = f(s + h * k3)
        s = s + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return s


@njit(cache=True)
def unicycle_substep_successors(state, accelerations, yaw_rates, dt, n):
    """For each action k, the states at ``dt, 2 dt, ..., n dt``: shape (A, n, 4)."""
    na = accelerations.shape[0]
    out = np.empty((na, n, 4))
    for k in range(na):
        for j in range(n):
            x1, y1, th1, v1 = unicycle_flow(
                state[0], state[1], state[2], state[3], accelerations[k], yaw_rates[k], (j + 1) * dt
            )
            out[k, j, 0] = x1
            out[k, j, 1] = y1
            out[k, j, 2] = th1
            out[k, j, 3] = v1
    return out
