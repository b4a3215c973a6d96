"""Vehicle corners against shapely; the safety predicates against direct shapely tests."""
import numpy as np
import shapely
import shapely.affinity
from hypothesis import given, settings
from hypothesis import strategies as st

from commonupproad.geometry.checks import SafetyChecker
from commonupproad.geometry.corners import vehicle_corners
from commonupproad.scenario import load_task
from commonupproad.scenario.shapes import Rectangle

finite = dict(allow_nan=False, allow_infinity=False)


@settings(max_examples=80, deadline=None)
@given(
    x=st.floats(-1e3, 1e3, **finite), y=st.floats(-1e3, 1e3, **finite), th=st.floats(-7, 7, **finite),
    length=st.floats(0.5, 20, **finite), width=st.floats(0.5, 4, **finite),
)
def test_corners_match_shapely_rectangle(x, y, th, length, width):
    got = vehicle_corners(np.array([x]), np.array([y]), np.array([th]), length, width)[0]
    box = shapely.box(-length / 2, -width / 2, length / 2, width / 2)
    ref = shapely.affinity.translate(shapely.affinity.rotate(box, th, origin=(0, 0), use_radians=True), x, y)
    poly = shapely.Polygon(got)
    assert poly.is_valid
    assert abs(poly.area - length * width) < 1e-6 * max(1.0, length * width)
    assert poly.symmetric_difference(ref).area < 1e-6 * max(1.0, length * width)
    # same corners as the scenario Rectangle shape (counter-clockwise, rear-right first)
    np.testing.assert_allclose(got, Rectangle(length, width, (x, y), th).vertices, atol=1e-9)


def test_checker_matches_shapely(demo_dir):
    task = load_task(demo_dir["overtake"])
    checker = SafetyChecker(task)
    rng = np.random.default_rng(0)
    x0, y0, x1, y1 = task.road.bounds
    n = 400
    states = np.column_stack([
        rng.uniform(x0 - 5, x1 + 5, n), rng.uniform(y0 - 3, y1 + 3, n), rng.uniform(-np.pi, np.pi, n), np.zeros(n),
    ])
    for ts in (0, 10, 25):
        offroad, collide = checker.unsafe(states, ts)
        for s, off, col in zip(states, offroad, collide):
            rect = Rectangle(task.ego.vehicle.length, task.ego.vehicle.width, (s[0], s[1]), s[2]).shapely
            assert off == (not task.road.drivable_area.covers(rect))
            hit = any(rect.intersects(o.shape.to_shapely()) for o in task.static_obstacles)
            for o in task.dynamic_obstacles:
                occ = o.occupancy_at(ts)
                hit |= occ is not None and rect.intersects(occ.to_shapely())
            assert col == hit
        assert offroad.any() and (~offroad).any()
    assert collide.any() or checker.unsafe(states, 0)[1].any()


def test_straddling_two_lanelets_is_on_road(demo_dir):
    task = load_task(demo_dir["overtake"])
    checker = SafetyChecker(task)
    # centred on the boundary between the two lanelets (y = 1.75): on the road
    off, _ = checker.unsafe(np.array([[20.0, 1.75, 0.0, 0.0]]), 0)
    assert not off[0]
    # half over the outer edge (y = -1.75): off the road
    off, _ = checker.unsafe(np.array([[20.0, -1.75, 0.0, 0.0]]), 0)
    assert off[0]


def test_margin_makes_near_misses_collisions(demo_dir):
    task = load_task(demo_dir["overtake"])
    parked = task.static_obstacles[0].shape
    # directly behind the parked car with a 0.3 m gap
    x = parked.center[0] - parked.length / 2 - task.ego.vehicle.length / 2 - 0.3
    s = np.array([[x, parked.center[1], 0.0, 0.0]])
    assert not SafetyChecker(task).unsafe(s, 0)[1][0]
    assert SafetyChecker(task, margin=0.5).unsafe(s, 0)[1][0]
