"""The unicycle kernels against a plain-Python RK4 reference."""
import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from commonupproad.dynamics.unicycle import (
    unicycle_flow,
    unicycle_rk4_reference,
    unicycle_samples,
    unicycle_step,
    unicycle_substep_successors,
    unicycle_successors,
)

finite = dict(allow_nan=False, allow_infinity=False)


@settings(max_examples=60, deadline=None)
@given(
    x=st.floats(-500, 500, **finite),
    y=st.floats(-500, 500, **finite),
    theta=st.floats(-7, 7, **finite),
    v=st.floats(0, 40, **finite),
    a=st.floats(-8, 8, **finite),
    omega=st.one_of(st.just(0.0), st.floats(-1.5, 1.5, **finite), st.floats(-1e-5, 1e-5, **finite)),
    t=st.floats(0.01, 1.5, **finite),
)
def test_closed_form_matches_rk4(x, y, theta, v, a, omega, t):
    got = np.array(unicycle_flow(x, y, theta, v, a, omega, t))
    ref = unicycle_rk4_reference([x, y, theta, v], a, omega, t, substeps=400)
    np.testing.assert_allclose(got, ref, atol=1e-6, rtol=1e-9)


def test_straight_line_and_circle():
    # straight: x advances by v t + a t^2 / 2
    x, y, th, v = unicycle_flow(0.0, 0.0, 0.0, 10.0, 2.0, 0.0, 1.0)
    assert (x, y, th, v) == (11.0, 0.0, 0.0, 12.0)
    # constant speed on a circle of radius v / omega returns to the start after one lap
    r = unicycle_flow(1.0, 2.0, 0.3, 5.0, 0.0, 0.5, 2 * math.pi / 0.5)
    np.testing.assert_allclose(r[:2], [1.0, 2.0], atol=1e-9)


@settings(max_examples=25, deadline=None)
@given(
    state=st.tuples(st.floats(-50, 50, **finite), st.floats(-50, 50, **finite),
                    st.floats(-3.2, 3.2, **finite), st.floats(0, 30, **finite)),
    n=st.integers(1, 6),
)
def test_batched_kernels_agree_with_flow(state, n):
    acc = np.array([-3.0, 0.0, 2.0, 1.0])
    yaw = np.array([0.3, 0.0, -0.3, 1e-8])
    s = np.array(state)
    succ = unicycle_successors(s, acc, yaw, 0.5)
    step = unicycle_step(np.tile(s, (4, 1)), acc, yaw, 0.5)
    sub = unicycle_substep_successors(s, acc, yaw, 0.1, n)
    for k in range(4):
        ref = np.array(unicycle_flow(*s, acc[k], yaw[k], 0.5))
        np.testing.assert_allclose(succ[k], ref)
        np.testing.assert_allclose(step[k], ref)
        samples = unicycle_samples(s, acc[k], yaw[k], 0.1, n)
        np.testing.assert_allclose(sub[k], samples)
        np.testing.assert_allclose(samples[-1], unicycle_flow(*s, acc[k], yaw[k], 0.1 * n), atol=1e-12)
