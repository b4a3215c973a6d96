"""The fail-safe manoeuvre library: lane following (pure pursuit on the KS model), keeping the speed, lane changes;
a plain-Python reference of the controller on vehiclemodels' KS, and states only the richer library saves."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from commonupproad.dynamics.ks import ks_bounds
from commonupproad.engine._failsafe_kernels import track_rollout
from commonupproad.engine.failsafe import LOOKAHEAD_MIN, LOOKAHEAD_TIME, MANOEUVRES, FailSafe, LaneSet
from commonupproad.errors import InputError
from commonupproad.game.options import preset
from commonupproad.game.timed_game import TimedGame
from commonupproad.scenario import load_task

from receding_roads import follower_road, two_lane_road
from test_failsafe import _params


def reference_track(state, lane, decel, dt, n_steps, substeps, rear):
    """Plain Python: the same pure-pursuit law, integrated by RK4 on vehiclemodels.vehicle_dynamics_ks."""
    from vehiclemodels.vehicle_dynamics_ks import vehicle_dynamics_ks

    p = _params()
    l_wb = p.a + p.b
    x, y, d, v, psi = (float(s) for s in state)
    z = [x - rear * math.cos(psi), y - rear * math.sin(psi), d, v if v > 1e-9 else 0.0, psi]
    k = int(np.argmin(np.hypot(lane[:, 0] - z[0], lane[:, 1] - z[1])))
    out = []
    h = dt / substeps
    for _ in range(n_steps):
        if z[3] > 1e-9:
            while k + 1 < len(lane) and math.dist(lane[k + 1], z[:2]) <= math.dist(lane[k], z[:2]):
                k += 1
            ld = max(LOOKAHEAD_MIN, LOOKAHEAD_TIME * z[3])
            m, walked = k, 0.0
            while m + 1 < len(lane) and walked < ld:
                walked += math.dist(lane[m + 1], lane[m])
                m += 1
            alpha = math.atan2(lane[m, 1] - z[1], lane[m, 0] - z[0]) - z[4]
            target = math.atan(2 * l_wb * math.sin(alpha) / max(math.dist(lane[m], z[:2]), 1e-6))
            target = min(max(target, p.steering.min), p.steering.max)
            u = [(target - z[2]) / dt, -min(decel, z[3] / dt) if decel > 0 else 0.0]

            def f(s):
                return vehicle_dynamics_ks(list(s), u, p)

            for _ in range(substeps):
                k1 = f(z)
                k2 = f([a + 0.5 * h * b for a, b in zip(z, k1)])
                k3 = f([a + 0.5 * h * b for a, b in zip(z, k2)])
                k4 = f([a + h * b for a, b in zip(z, k3)])
                z = [a + h / 6.0 * (b1 + 2 * b2 + 2 * b3 + b4) for a, b1, b2, b3, b4 in zip(z, k1, k2, k3, k4)]
            if z[3] < 1e-9:
                z[3] = 0.0
        out.append([z[0] + rear * math.cos(z[4]), z[1] + rear * math.sin(z[4]), z[2], z[3], z[4]])
    return np.array(out)


@settings(max_examples=12, deadline=None)
@given(v=st.floats(0.0, 25.0), y0=st.floats(-3.0, 3.0), psi=st.floats(-0.3, 0.3), decel=st.sampled_from([0.0, 3.0, 8.0]))
def test_track_rollout_matches_reference(v, y0, psi, decel):
    p = _params()
    rear = p.b
    bounds = ks_bounds(p)
    xs = np.arange(0.0, 200.0, 1.0)
    bend = np.column_stack([xs, 0.002 * np.maximum(xs - 60.0, 0.0) ** 2 / 10])  # straight, then a gentle bend
    state = np.array([[10.0, y0, 0.0, v, psi]])
    n = 25
    samples, stop, ok = track_rollout(state, np.array([0]), bend, np.array([0, len(bend)]), decel, 0.1, n, 4, rear,
                                      bounds, LOOKAHEAD_TIME, LOOKAHEAD_MIN)
    ref = reference_track(state[0], bend, decel, 0.1, n, 4, rear)
    np.testing.assert_allclose(samples[0], ref, atol=1e-6)


def test_lane_following_converges_and_keeps_the_speed():
    p = _params()
    bounds = ks_bounds(p)
    lane = np.column_stack([np.arange(0.0, 300.0, 1.0), np.zeros(300)])
    state = np.array([[5.0, 3.0, 0.0, 12.0, 0.0]])  # 3 m beside the lane
    samples, stop, ok = track_rollout(state, np.array([0]), lane, np.array([0, 300]), 0.0, 0.1, 80, 4, p.b, bounds,
                                      LOOKAHEAD_TIME, LOOKAHEAD_MIN)
    assert abs(samples[0, -1, 1]) < 0.3 and abs(samples[0, -1, 4]) < 0.05  # on the centre line, along it
    np.testing.assert_allclose(samples[0, :, 3], 12.0)  # the speed is kept
    assert stop[0] == 80 and ok[0]
    braking, stop, _ = track_rollout(state, np.array([0]), lane, np.array([0, 300]), 8.0, 0.1, 30, 4, p.b, bounds,
                                     LOOKAHEAD_TIME, LOOKAHEAD_MIN)
    assert braking[0, stop[0], 3] == 0.0 and stop[0] <= 16


def test_lanes_of_a_two_lane_road(tmp_path):
    task = load_task(two_lane_road(tmp_path / "two.xml", 150.0, 10.0, 60.0, (120.0, 140.0), (0, 80)))
    lanes = LaneSet.from_road(task.road)
    real = np.array([[10.0, -2.0, 0.0, 10.0, 0.0], [10.0, -2.0, 0.0, 10.0, math.pi], [10.0, 2.0, 0.0, 10.0, 0.0]])
    idx, own = lanes.candidates(real, own=True)
    assert idx.tolist() == [0, 2]  # the reversed state has no lane running its way
    jdx, adj = lanes.candidates(real, own=False)
    assert jdx.tolist() == [0, 2] and set(adj.tolist()) == set(own.tolist()) and adj[0] != own[0]


def test_a_lane_change_saves_a_state_braking_cannot(tmp_path):
    # two lanes; a faster car 25 m behind in the ego's lane: braking or keeping the lane is rammed, changing into
    # the free left lane is not
    task = load_task(follower_road(tmp_path / "change.xml", lanes=2, ego_x=30.0, v0=10.0, follower_x=5.0,
                                   follower_v=14.0))
    game = TimedGame(task, preset("default", horizon=60))
    real = np.array([[30.0, -2.0, 0.0, 10.0, 0.0]])
    assert not FailSafe(game).check(real, 0)[0]
    library = FailSafe(game, manoeuvres=MANOEUVRES)
    ok, kind = library.check_kinds(real, 0)
    assert ok[0] and MANOEUVRES[kind[0]].startswith("change_")
    man = library.manoeuvre(real[0], 0)
    assert man.safe and man.kind == MANOEUVRES[kind[0]] and man.states[-1, 1] > 1.0  # it ends in the left lane
    assert library.first_violation(man.states, np.arange(1, len(man.states) + 1)) is None


def test_keeping_the_speed_saves_a_state_with_a_car_behind(tmp_path):
    # one lane; a car 25 m behind at 14 m/s; the ego at 20 m/s: braking is rammed, keeping 20 m/s is not
    task = load_task(follower_road(tmp_path / "behind.xml", length=400.0, lanes=1, ego_x=30.0, v0=20.0,
                                   follower_x=5.0, follower_v=14.0, steps=60))
    game = TimedGame(task, preset("default", horizon=20))
    real = np.array([[30.0, -2.0, 0.0, 20.0, 0.0]])
    assert not FailSafe(game).check(real, 0)[0]
    assert FailSafe(game, rear_end="follower").check(real, 0)[0]  # only under the follower assumption
    ok, kind = FailSafe(game, manoeuvres=MANOEUVRES).check_kinds(real, 0)
    assert ok[0] and MANOEUVRES[kind[0]] == "lane_keep"


def test_manoeuvre_library_is_validated(tmp_path):
    task = load_task(follower_road(tmp_path / "v.xml"))
    game = TimedGame(task, preset("default", horizon=4))
    for bad in ((), ("lane_keep",), ("brake", "fly")):
        with pytest.raises(InputError):
            FailSafe(game, manoeuvres=bad)


def test_no_safe_plan_names_the_obstacle_and_what_was_tried(tmp_path):
    from commonupproad.engine.receding import RecedingOptions, plan_receding
    from commonupproad.engine.verdict import Verdict

    # one lane, a faster car behind; braking is the only fail-safe manoeuvre, so every stage's terminal is rammed
    path = follower_road(tmp_path / "explain.xml", lanes=1)
    task = load_task(path)
    plan = plan_receding(task, route=None, ropts=RecedingOptions(manoeuvres=("brake",), retry_horizons=()))
    assert plan.verdict == Verdict.NO_SAFE_PLAN
    e = plan.explanation
    assert e["time_step"] == 0 and e["manoeuvres"] == ["brake"]
    assert len(e["tried"]) == 4 and {t["horizon_periods"] for t in e["tried"]} == {3, 4}
    assert any(t["steering_level"] == 1 for t in e["tried"]) and not any(t["strategy"] for t in e["tried"])
    hit = e["defeated_by"][0]
    follower = task.dynamic_obstacles[0].id
    assert hit["manoeuvre"] == "brake" and f"obstacle {follower}" in hit["what"] and hit["time_step"] > 0
    assert f"obstacle {follower}" in e["summary"] and e["summary"] in plan.notes


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 40))
def test_lanes_aligned_kernel_matches_the_reference(seed, n):
    """The kernel behind LaneSet.candidates gives LaneSet._aligned's verdict for every (state, lane) pair: lanes
    of random wiggly polylines, states anywhere near them with any heading."""
    from commonupproad.engine._failsafe_kernels import lanes_aligned

    rng = np.random.default_rng(seed)
    lines = []
    for _ in range(int(rng.integers(1, 5))):
        m = int(rng.integers(2, 60))
        heading = np.cumsum(rng.normal(0.0, 0.3, m))
        pts = np.cumsum(np.column_stack([np.cos(heading), np.sin(heading)]), axis=0) + rng.uniform(-20, 20, 2)
        lines.append(pts)
    offsets = np.concatenate([[0], np.cumsum([len(p) for p in lines])]).astype(np.int64)
    points = np.ascontiguousarray(np.vstack(lines))
    lanes = LaneSet(points, offsets, np.arange(len(lines)), (), tuple((k,) for k in range(len(lines))),
                    tuple(() for _ in lines))
    real = np.column_stack([rng.uniform(-40, 40, n), rng.uniform(-40, 40, n), np.zeros(n), np.ones(n),
                            rng.uniform(-np.pi, np.pi, n)])
    state = rng.integers(0, n, 3 * n).astype(np.int64)
    lane = rng.integers(-1, len(lines), 3 * n).astype(np.int64)
    got = lanes_aligned(real, state, lane, offsets, points)
    want = [lanes._aligned((int(l),) if l >= 0 else (), real[i]) for i, l in zip(state, lane)]
    assert got.tolist() == want
