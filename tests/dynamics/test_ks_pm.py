"""The KS and PM kernels against plain-Python references built on CommonRoad's own code."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from vehiclemodels.utils.acceleration_constraints import acceleration_constraints
from vehiclemodels.utils.steering_constraints import steering_constraints
from vehiclemodels.vehicle_dynamics_ks import vehicle_dynamics_ks
from vehiclemodels.vehicle_parameters import setup_vehicle_parameters

from commonupproad.dynamics.ks import (
    B_A_MAX,
    B_STEERING_MAX,
    B_STEERING_MIN,
    B_STEERING_RATE_MAX,
    B_STEERING_RATE_MIN,
    B_V_MAX,
    B_V_MIN,
    B_V_SWITCH,
    B_WHEELBASE,
    DELTA,
    PSI,
    V,
    ks_bounds,
    ks_flow,
    ks_rhs,
    ks_successors,
)
from commonupproad.dynamics.params import ks_input_box, official_parameters
from commonupproad.dynamics.pm import pm_flow, pm_input_allowed, pm_successors
from commonupproad.scenario.task import VehicleParameters

finite = dict(allow_nan=False, allow_infinity=False)

P = setup_vehicle_parameters(vehicle_id=2)  # BMW 320i
BOUNDS = ks_bounds(P)
L_WB = P.a + P.b
D_MIN, D_MAX = P.steering.min, P.steering.max
R_MIN, R_MAX = P.steering.v_min, P.steering.v_max
V_MIN, V_MAX, V_SW, A_MAX = P.longitudinal.v_min, P.longitudinal.v_max, P.longitudinal.v_switch, P.longitudinal.a_max

T, SUBSTEPS = 0.1, 20  # ks_flow under test: h = 0.005 s
REF_SUBSTEPS = 2000  # reference: h = 5e-5 s


def ks_reference(state, v_delta, a, t, substeps=REF_SUBSTEPS):
    """Plain-Python RK4 whose RHS is CommonRoad's ``vehicle_dynamics_ks`` (constraints included)."""
    s = [float(z) for z in state]
    u = [v_delta, a]
    h = t / substeps
    for _ in range(substeps):
        k1 = vehicle_dynamics_ks(s, u, P)
        k2 = vehicle_dynamics_ks([s[i] + 0.5 * h * k1[i] for i in range(5)], u, P)
        k3 = vehicle_dynamics_ks([s[i] + 0.5 * h * k2[i] for i in range(5)], u, P)
        k4 = vehicle_dynamics_ks([s[i] + h * k3[i] for i in range(5)], u, P)
        s = [s[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) for i in range(5)]
    return np.array(s)


def ks_tolerance(state, v_delta, a, t, substeps):
    """Per-component error bound of ``substeps``-step RK4 against the (near-exact) reference.

    Smooth RHS: RK4 is 4th order, error ~ (omega h)^4.  The constraints make the
    RHS discontinuous at the steering and speed limits (RK4 error O(h) there: the
    state can cross the limit by up to h |rate| / 2) and kinked at v_switch
    (error O(h^2)); those errors in delta and v propagate to psi and the position.
    """
    h = t / substeps
    d, v = state[DELTA], state[V]
    r = max(abs(R_MIN), abs(R_MAX))
    d_reach = abs(d) + t * r + h * r
    v_abs = abs(v) + t * A_MAX + h * A_MAX
    omega = v_abs / L_WB * math.tan(min(d_reach, 1.5))
    sec2 = 1.0 + math.tan(min(d_reach, 1.5)) ** 2
    # steering limit reachable within t (with a substep's slack)?
    e_d = 1e-12
    if min(abs(d - D_MAX), abs(d - D_MIN)) <= t * r + h * r:
        e_d += h * r
    e_v = 1e-9
    v_reach = t * A_MAX + h * A_MAX
    if abs(v - V_MAX) <= v_reach:  # the positive limit there is a_max v_switch / v
        e_v += h * A_MAX * min(1.0, V_SW / max(V_MAX - v_reach, 1e-9))
    if abs(v - V_MIN) <= v_reach:
        e_v += h * A_MAX
    if abs(v - V_SW) <= v_reach:
        e_v += 2.0 * h * h * A_MAX * A_MAX / V_SW
    smooth = (omega * h) ** 4 * (1.0 + omega) * (1.0 + v_abs) * t
    e_p = 1e-9 + smooth + t * (e_v * math.tan(min(d_reach, 1.5)) + v_abs * sec2 * e_d) / L_WB
    e_xy = 1e-9 + smooth + t * (e_v + v_abs * e_p)
    return np.array([e_xy, e_xy, e_d, e_v, e_p])


deltas = st.one_of(
    st.floats(D_MIN, D_MAX, **finite),
    st.floats(0.0, 0.06, **finite).map(lambda e: D_MAX - e),
    st.floats(0.0, 0.06, **finite).map(lambda e: D_MIN + e),
    st.sampled_from([D_MIN, D_MAX, 0.0]),
)
speeds = st.one_of(
    st.floats(V_MIN, V_MAX, **finite),
    st.floats(-1.5, 1.5, **finite).map(lambda e: V_SW + e),
    st.floats(0.0, 1.5, **finite).map(lambda e: V_MAX - e),
    st.floats(0.0, 1.5, **finite).map(lambda e: V_MIN + e),
    st.sampled_from([V_MIN, V_MAX, V_SW, 0.0]),
)
steering_rates = st.one_of(st.floats(-0.6, 0.6, **finite), st.sampled_from([R_MIN, R_MAX, 0.0, -0.6, 0.6]))
accelerations = st.one_of(st.floats(-15.0, 15.0, **finite), st.sampled_from([-A_MAX, A_MAX, 0.0, -15.0, 15.0]))
states = st.tuples(st.floats(-100, 100, **finite), st.floats(-100, 100, **finite), deltas, speeds,
                   st.floats(-7, 7, **finite))


# ------------------------------------------------------------------------------------------- KS
def test_bounds_layout_and_params():
    raw = official_parameters(2)
    assert raw == setup_vehicle_parameters(vehicle_id=2)
    ours = VehicleParameters(
        vehicle_type="BMW_320i", vehicle_id=2, length=raw.l, width=raw.w, a=raw.a, b=raw.b,
        steering_min=raw.steering.min, steering_max=raw.steering.max,
        steering_rate_min=raw.steering.v_min, steering_rate_max=raw.steering.v_max,
        v_min=raw.longitudinal.v_min, v_max=raw.longitudinal.v_max,
        v_switch=raw.longitudinal.v_switch, a_max=raw.longitudinal.a_max,
    )
    b = ks_bounds(ours)
    assert b.dtype == np.float64 and b.shape == (9,)
    np.testing.assert_array_equal(b, ks_bounds(raw))
    assert b[B_WHEELBASE] == ours.wheelbase
    assert (b[B_STEERING_MIN], b[B_STEERING_MAX]) == (-1.066, 1.066)
    assert (b[B_STEERING_RATE_MIN], b[B_STEERING_RATE_MAX]) == (-0.4, 0.4)
    assert (b[B_V_MIN], b[B_V_MAX], b[B_V_SWITCH], b[B_A_MAX]) == (-13.9, 50.8, 7.319, 11.5)
    assert ks_input_box(raw) == ((-0.4, 0.4), (-11.5, 11.5))
    assert ks_input_box(ours) == ks_input_box(raw)


def test_input_box_matches_drivability_checker():
    vd = pytest.importorskip("commonroad_dc.feasibility.vehicle_dynamics")
    from commonroad.common.solution import VehicleType

    for vid, vt in [(1, VehicleType.FORD_ESCORT), (2, VehicleType.BMW_320i), (3, VehicleType.VW_VANAGON)]:
        ib = vd.VehicleDynamics.KS(vt).input_bounds
        (rmin, rmax), (amin, amax) = ks_input_box(official_parameters(vid))
        np.testing.assert_array_equal(ib.lb, [rmin, amin])
        np.testing.assert_array_equal(ib.ub, [rmax, amax])


@settings(max_examples=200, deadline=None)
@given(state=states, v_delta=steering_rates, a=accelerations)
def test_rhs_is_commonroads(state, v_delta, a):
    got = ks_rhs(np.array(state), v_delta, a, BOUNDS)
    ref = vehicle_dynamics_ks(list(state), [v_delta, a], P)
    np.testing.assert_allclose(got, ref, rtol=1e-15, atol=0.0)
    # the constrained inputs are reproduced exactly
    assert got[DELTA] == steering_constraints(state[DELTA], v_delta, P.steering)
    assert got[V] == acceleration_constraints(state[V], a, P.longitudinal)


@settings(max_examples=50, deadline=None)
@given(state=states, v_delta=steering_rates, a=accelerations)
def test_flow_matches_reference(state, v_delta, a):
    got = ks_flow(np.array(state), v_delta, a, T, SUBSTEPS, BOUNDS)
    ref = ks_reference(state, v_delta, a, T)
    tol = ks_tolerance(state, v_delta, a, T, SUBSTEPS)
    err = np.abs(got - ref)
    assert np.all(err <= tol), (err, tol)


# One case per constraint regime (hypothesis' examples do not always hit each of them).
REGIMES = {
    "steering crosses max": ([0.0, 0.0, D_MAX - 0.01, 10.0, 0.3], 0.4, 0.0),
    "steering crosses min, rate clipped": ([0.0, 0.0, D_MIN + 0.02, 3.0, -1.0], -0.6, 1.0),
    "steering at max, pushing": ([5.0, -3.0, D_MAX, 20.0, 2.0], 0.3, -2.0),
    "steering at min, released": ([5.0, -3.0, D_MIN, 20.0, 2.0], 0.3, -2.0),
    "steering rate clipped": ([0.0, 0.0, 0.2, 15.0, 0.0], 0.55, 0.0),
    "v crosses v_switch": ([0.0, 0.0, 0.1, V_SW - 0.3, 0.5], 0.0, 11.5),
    "above v_switch, a clipped": ([0.0, 0.0, -0.05, 30.0, 0.5], 0.1, 11.5),
    "above v_switch, a over a_max": ([0.0, 0.0, 0.05, 20.0, 0.5], -0.1, 15.0),
    "v crosses v_max": ([0.0, 0.0, 0.01, V_MAX - 0.05, 0.0], 0.0, 5.0),
    "v at v_max, pushing": ([0.0, 0.0, 0.01, V_MAX, 1.0], 0.0, 11.5),
    "v at v_max, braking": ([0.0, 0.0, 0.01, V_MAX, 1.0], 0.0, -3.0),
    "v crosses v_min": ([0.0, 0.0, 0.3, V_MIN + 0.4, 3.0], 0.2, -11.5),
    "v at v_min, pushing": ([0.0, 0.0, 0.3, V_MIN, 3.0], 0.2, -20.0),
    "braking clipped to -a_max": ([0.0, 0.0, 0.0, 20.0, 0.0], 0.0, -14.0),
    "reversing, full lock": ([10.0, 10.0, 1.0, -5.0, -2.0], 0.4, -5.0),
}


@pytest.mark.parametrize("name", list(REGIMES))
def test_flow_matches_reference_per_regime(name):
    state, v_delta, a = REGIMES[name]
    got = ks_flow(np.array(state), v_delta, a, T, SUBSTEPS, BOUNDS)
    ref = ks_reference(state, v_delta, a, T)
    err = np.abs(got - ref)
    tol = ks_tolerance(state, v_delta, a, T, SUBSTEPS)
    assert np.all(err <= tol), (err, tol)


@settings(max_examples=20, deadline=None)
@given(
    state=st.tuples(st.floats(-100, 100, **finite), st.floats(-100, 100, **finite), st.floats(-0.5, 0.5, **finite),
                    st.floats(10.0, 30.0, **finite), st.floats(-7, 7, **finite)),
    v_delta=st.floats(-0.4, 0.4, **finite),
    a=st.floats(-2.0, 0.0, **finite),
)
def test_flow_is_fourth_order_away_from_limits(state, v_delta, a):
    """No constraint is active (speed stays above v_switch, the limits are out of reach): RK4 is 4th order."""
    ref = ks_reference(state, v_delta, a, T, substeps=400)
    e10 = np.abs(ks_flow(np.array(state), v_delta, a, T, 10, BOUNDS) - ref).max()
    e20 = np.abs(ks_flow(np.array(state), v_delta, a, T, 20, BOUNDS) - ref).max()
    assert e20 < 1e-8
    if e10 > 1e-10:  # below that, round-off dominates and the ratio says nothing about the order
        assert e20 <= e10 / 10.0 + 1e-12  # 2^4 = 16 in theory


@settings(max_examples=25, deadline=None)
@given(state=states, n=st.integers(1, 6), substeps=st.integers(1, 5))
def test_successors_agree_with_flow(state, n, substeps):
    inputs = np.array([[-0.4, -11.5], [0.0, 0.0], [0.4, 11.5], [0.25, -3.0], [-0.6, 15.0]])
    s0 = np.array(state)
    states2 = np.vstack([s0, s0 + [1.0, -2.0, 0.01, 0.5, 0.2]])
    dt = 0.1
    out = ks_successors(states2, inputs, dt, n, substeps, BOUNDS)
    assert out.shape == (2, len(inputs), n, 5)
    for i in range(2):
        for k, (vd, a) in enumerate(inputs):
            s = states2[i]
            for j in range(n):
                s = ks_flow(s, vd, a, dt, substeps, BOUNDS)
                np.testing.assert_allclose(out[i, k, j], s, rtol=1e-13, atol=1e-12)


def test_successors_shapes_and_empty():
    inputs = np.zeros((3, 2))
    assert ks_successors(np.zeros((4, 5)), inputs, 0.1, 5, 2, BOUNDS).shape == (4, 3, 5, 5)
    assert ks_successors(np.zeros((0, 5)), inputs, 0.1, 5, 2, BOUNDS).shape == (0, 3, 5, 5)


def test_straight_line():
    # delta = 0, v_delta = 0: straight line along psi; RK4 is exact for the quadratic x(t)
    s = ks_flow(np.array([1.0, 2.0, 0.0, 5.0, 0.0]), 0.0, 2.0, 1.0, 10, BOUNDS)  # v stays below v_switch
    np.testing.assert_allclose(s, [1.0 + 5.0 + 1.0, 2.0, 0.0, 7.0, 0.0], atol=1e-12)
    psi = 0.7
    s = ks_flow(np.array([0.0, 0.0, 0.0, 20.0, psi]), 0.0, 0.0, 2.0, 3, BOUNDS)
    np.testing.assert_allclose(s, [40.0 * math.cos(psi), 40.0 * math.sin(psi), 0.0, 20.0, psi], atol=1e-12)


@pytest.mark.parametrize("substeps", [1, 4, 20])
def test_steering_angle_saturates(substeps):
    """Saturating steering rates drive delta to its limit and hold it there; RK4 may cross the
    limit by at most h |rate| / 2 (the RHS is discontinuous there)."""
    dt = 0.1
    h = dt / substeps
    d0 = np.linspace(D_MIN, D_MAX, 41)
    s = np.column_stack([np.zeros(41), np.zeros(41), d0, np.full(41, 5.0), np.zeros(41)])
    inputs = np.array([[-0.6, 0.0], [-0.4, 0.0], [0.4, 0.0], [0.6, 0.0]])
    out = ks_successors(s, inputs, dt, 60, substeps, BOUNDS)  # 6 s: every delta reaches its limit
    slack = 0.5 * h * R_MAX + 1e-12
    d = out[..., DELTA]
    assert d.max() <= D_MAX + slack and d.min() >= D_MIN - slack
    np.testing.assert_allclose(d[:, :2, -1], D_MIN, atol=slack)
    np.testing.assert_allclose(d[:, 2:, -1], D_MAX, atol=slack)
    # rates are clipped to the official box: |delta change per sample| <= dt * 0.4
    steps = np.abs(np.diff(np.concatenate([d0[:, None, None].repeat(4, 1), d], axis=2), axis=2))
    assert steps.max() <= dt * R_MAX + 1e-12


@pytest.mark.parametrize("substeps", [1, 4, 20])
def test_speed_limits(substeps):
    dt = 0.1
    h = dt / substeps
    v0 = np.array([V_MIN, -5.0, 0.0, V_SW, 30.0, 49.0, V_MAX])
    s = np.column_stack([np.zeros(7), np.zeros(7), np.full(7, 0.02), v0, np.zeros(7)])
    inputs = np.array([[0.0, 15.0], [0.0, A_MAX], [0.0, -A_MAX], [0.0, -15.0]])
    out = ks_successors(s, inputs, dt, 200, substeps, BOUNDS)  # 20 s
    v = out[..., V]
    pos_limit_at_vmax = A_MAX * V_SW / V_MAX
    assert v.max() <= V_MAX + 0.5 * h * pos_limit_at_vmax + 1e-12
    assert v.min() >= V_MIN - 0.5 * h * A_MAX - 1e-12
    np.testing.assert_allclose(v[:, 3:, -1], V_MIN, atol=0.5 * h * A_MAX + 1e-12)
    # above v_switch the acceleration is limited to a_max v_switch / v (v only grows under a > 0)
    acc = np.diff(v[:, :2, :], axis=2) / dt
    v_start = v[:, :2, :-1]
    fast = v_start > V_SW
    assert np.all(acc[fast] <= A_MAX * V_SW / v_start[fast] + 1e-9)
    # from v_switch and above, v^2 grows at 2 a_max v_switch: v_max is reached within 16 s
    np.testing.assert_allclose(v[3:, :2, -1], V_MAX, atol=0.5 * h * pos_limit_at_vmax + 1e-12)


# ------------------------------------------------------------------------------------------- PM
def pm_reference(state, ax, ay, t, substeps=50):
    s = np.array(state, dtype=float)

    def f(z):
        return np.array([z[2], z[3], ax, ay])

    h = t / substeps
    for _ in range(substeps):
        k1 = f(s)
        k2 = f(s + 0.5 * h * k1)
        k3 = f(s + 0.5 * h * k2)
        k4 = f(s + h * k3)
        s = s + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return s


@settings(max_examples=50, deadline=None)
@given(
    state=st.tuples(st.floats(-500, 500, **finite), st.floats(-500, 500, **finite),
                    st.floats(-50, 50, **finite), st.floats(-50, 50, **finite)),
    ax=st.floats(-12, 12, **finite),
    ay=st.floats(-12, 12, **finite),
    t=st.floats(0.0, 2.0, **finite),
)
def test_pm_closed_form_matches_rk4(state, ax, ay, t):
    np.testing.assert_allclose(pm_flow(np.array(state), ax, ay, t), pm_reference(state, ax, ay, t),
                               rtol=1e-12, atol=1e-9)


@settings(max_examples=25, deadline=None)
@given(
    state=st.tuples(st.floats(-50, 50, **finite), st.floats(-50, 50, **finite),
                    st.floats(-30, 30, **finite), st.floats(-30, 30, **finite)),
    n=st.integers(1, 6),
)
def test_pm_successors_agree_with_flow(state, n):
    inputs = np.array([[-11.5, 0.0], [0.0, 0.0], [3.0, -4.0], [8.0, 8.0]])
    states2 = np.vstack([state, np.array(state) + [1.0, 2.0, -3.0, 0.5]])
    out = pm_successors(states2, inputs, 0.1, n)
    assert out.shape == (2, 4, n, 4)
    for i in range(2):
        for k, (ax, ay) in enumerate(inputs):
            for j in range(n):
                np.testing.assert_array_equal(out[i, k, j], pm_flow(states2[i], ax, ay, (j + 1) * 0.1))
            # chaining one-step flows gives the same states up to rounding
            s = states2[i]
            for j in range(n):
                s = pm_flow(s, ax, ay, 0.1)
            np.testing.assert_allclose(out[i, k, -1], s, rtol=1e-12, atol=1e-10)


def test_pm_input_allowed():
    a_max = A_MAX
    u = np.array([[0.0, 0.0], [a_max, 0.0], [0.0, -a_max], [a_max, 1e-6], [8.0, 8.0], [8.0, 8.3], [-6.9, 9.2],
                  [-6.9, 9.21]])
    np.testing.assert_array_equal(pm_input_allowed(u, a_max), [True, True, True, False, True, False, True, False])
    assert pm_input_allowed(u.reshape(2, 4, 2), a_max).shape == (2, 4)
    assert bool(pm_input_allowed([3.0, 4.0], 5.0)) and not bool(pm_input_allowed([3.0, 4.0 + 1e-9], 5.0))
    with pytest.raises(ValueError):
        pm_input_allowed(np.zeros((3, 3)), a_max)


def test_pm_input_allowed_matches_drivability_checker():
    vd = pytest.importorskip("commonroad_dc.feasibility.vehicle_dynamics")
    from commonroad.common.solution import VehicleType

    pm = vd.VehicleDynamics.PM(VehicleType.BMW_320i)
    rng = np.random.default_rng(7)
    ang = rng.uniform(-math.pi, math.pi, 300)
    rad = A_MAX * rng.choice([0.5, 1.0 - 1e-12, 1.0, 1.0 + 1e-12, 1.5], 300)
    u = np.column_stack([rad * np.cos(ang), rad * np.sin(ang)])
    expected = [not pm.violates_friction_circle(np.zeros(4), row) for row in u]
    np.testing.assert_array_equal(pm_input_allowed(u, pm.parameters.longitudinal.a_max), expected)
