"""Route guidance from commonroad-route-planner."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import shapely

from commonupproad.scenario import load_task
from commonupproad.scenario.route import Route, goal_interval, route_for_file

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "engine"))
from receding_roads import straight_road  # noqa: E402


def test_straight_road_route(tmp_path):
    path = straight_road(tmp_path / "r.xml", 120.0, 10.0, (70.0, 90.0), (0, 100))
    task = load_task(path)
    route = route_for_file(path, task=task)
    assert route.lanelet_ids == (100,)
    lo, hi = route.goal_s
    assert lo == pytest.approx(70.5, abs=0.2) and hi == pytest.approx(89.5, abs=0.2)
    s, lat = route.locate(np.array([5.0, 50.0, 80.0, 100.0]), np.array([0.0, 1.0, 0.0, -0.5]))
    np.testing.assert_allclose(s, [5.0, 50.0, 80.0, 100.0], atol=0.05)
    np.testing.assert_allclose(lat, [0.0, 1.0, 0.0, 0.5], atol=0.05)
    rem = route.remaining(s)
    assert rem[0] == pytest.approx(lo - 5.0, abs=0.05) and rem[2] == 0.0
    assert rem[3] == pytest.approx(100.0 - hi, abs=0.05)  # overshooting counts


def test_goal_interval_edges():
    path = np.array([[0.0, 0.0], [10.0, 0.0]])
    assert goal_interval(path, None) is None
    assert goal_interval(path, shapely.box(20, -1, 30, 1)) is None
    assert goal_interval(path, shapely.box(4, -1, 6, 1), margin=0.5) == pytest.approx((4.5, 5.5))
    lo, hi = goal_interval(path, shapely.box(4.8, -1, 5.2, 1), margin=0.5)
    assert lo == hi == pytest.approx(5.0)
    r = Route((1,), path, "regular", None)
    assert r.remaining(np.array([4.0]))[0] == pytest.approx(6.0)  # no goal stretch: to the route's end


def test_shared_route(shared_dir):
    path = shared_dir / "scenarios" / "dev" / "DEU_Test-1_1_T-1.xml"
    task = load_task(path)
    route = route_for_file(path, task=task)
    assert route.goal_s is not None and route.length > 50
    s, lat = route.locate(*[np.array([c]) for c in task.ego.initial_state.position])
    assert lat[0] < 1.0 and route.remaining(s)[0] > 10


def test_advisory_speed_slows_for_a_curve_ahead():
    """Straight 200 m, then a quarter circle of radius 25 m: sqrt(a_lat R) in the curve, the braking
    envelope before it, unbounded-ish on the straight far before it."""
    R, a_lat, decel = 25.0, 4.0, 3.0
    straight = np.column_stack([np.linspace(0.0, 200.0, 201), np.zeros(201)])
    phi = np.linspace(0.0, np.pi / 2, 120)[1:]
    arc = np.column_stack([200.0 + R * np.sin(phi), R - R * np.cos(phi)])
    route = Route((1,), np.vstack([straight, arc]), "regular", None)
    v_curve = np.sqrt(a_lat * R)  # 10 m/s
    s_mid = 200.0 + R * np.pi / 4
    assert route.advisory_speed(s_mid, lateral=a_lat, decel=decel) == pytest.approx(v_curve, rel=0.05)
    # 60 m before the curve (and before the smoothing window): the braking envelope
    env = np.sqrt(v_curve ** 2 + 2 * decel * 60.0)
    assert route.advisory_speed(140.0, lateral=a_lat, decel=decel) == pytest.approx(env, rel=0.05)
    far = route.advisory_speed(np.array([0.0, 50.0]), lateral=a_lat, decel=decel)
    assert (far > 30.0).all() and far[0] > far[1]
    # monotone non-increasing towards the curve on the straight
    s = np.linspace(0.0, 195.0, 50)
    assert (np.diff(route.advisory_speed(s, lateral=a_lat, decel=decel)) <= 1e-9).all()


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(2, 60), st.integers(1, 200), st.floats(0.05, 80.0),
       st.floats(0.1, 30.0))
def test_locate_on_polyline_is_shapelys_projection(seed, m, n, spread, step):
    """The pruned nearest-segment search gives shapely's line_locate_point and distance on the whole path."""
    from commonupproad.scenario.route import locate_on_polyline

    rng = np.random.default_rng(seed)
    path = np.cumsum(rng.normal(size=(m, 2)) * step, axis=0)
    if np.hypot(*np.diff(path, axis=0).T).min() < 1e-6:
        return
    centre = path[rng.integers(m)]
    x, y = centre[0] + rng.normal(size=n) * spread, centre[1] + rng.normal(size=n) * spread
    line, pts = shapely.LineString(path), shapely.points(x, y)
    s, lat = locate_on_polyline(path, x, y)
    np.testing.assert_allclose(lat, shapely.distance(line, pts), atol=1e-9)
    # the arc length may differ only where two parts of the path are equally near (then both are nearest)
    s_ref = shapely.line_locate_point(line, pts)
    at = shapely.line_interpolate_point(line, s)
    np.testing.assert_allclose(shapely.distance(at, pts), lat, atol=1e-7)
    assert np.mean(np.abs(s - s_ref) < 1e-6) > 0.95


def test_signed_curvature_of_a_circle():
    """A left arc of radius 20 m has curvature +1/20, the same arc driven clockwise -1/20; straight: 0."""
    a = np.linspace(0.0, np.pi, 400)
    left = Route((1,), np.stack([20 * np.sin(a), 20 - 20 * np.cos(a)], axis=1), "regular", None)
    right = Route((1,), np.stack([20 * np.sin(a), -20 + 20 * np.cos(a)], axis=1), "regular", None)
    mid = np.linspace(5.0, left.length - 5.0, 20)
    np.testing.assert_allclose(left.curvature(mid), 1 / 20, rtol=0.02)
    np.testing.assert_allclose(right.curvature(mid), -1 / 20, rtol=0.02)
    line = Route((1,), np.array([[0.0, 0.0], [50.0, 0.0]]), "regular", None)
    np.testing.assert_allclose(line.curvature([10.0, 25.0]), 0.0, atol=1e-12)
