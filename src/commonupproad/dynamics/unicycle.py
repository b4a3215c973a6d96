"""The paper's unicycle model as numba kernels.

State ``[x, y, theta, v]``, input ``[a, omega]`` held constant over a step:
``x' = v cos(theta)``, ``y' = v sin(theta)``, ``v' = a``, ``theta' = omega``.
The ODE has a closed-form solution, used here (no integration error).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Below this |omega| (rad/s) the straight-line limit (second-order Taylor) is used.
OMEGA_EPS = 1e-6

X, Y, THETA, V = 0, 1, 2, 3


@njit(cache=True)
def unicycle_flow(x, y, theta, v, a, omega, t):
    """Exact state after time ``t`` from ``(x, y, theta, v)`` under ``(a, omega)``."""
    v1 = v + a * t
    th1 = theta + omega * t
    if abs(omega) > OMEGA_EPS:
        s0, c0 = math.sin(theta), math.cos(theta)
        s1, c1 = math.sin(th1), math.cos(th1)
        x1 = x + (v1 * s1 - v * s0) / omega + a * (c1 - c0) / (omega * omega)
        y1 = y + (-v1 * c1 + v * c0) / omega + a * (s1 - s0) / (omega * omega)
    else:
        # distance along the arc, heading taken at mid-way (exact to O(omega * t^2))
        d = v * t + 0.5 * a * t * t
        thm = theta + 0.5 * omega * t
        x1 = x + d * math.cos(thm)
        y1 = y + d * math.sin(thm)
    return x1, y1, th1, v1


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
