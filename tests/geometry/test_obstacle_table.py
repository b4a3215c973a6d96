"""ObstacleTable: convex pieces per time step, and its collide kernel against the task's own shapes."""
from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import shapely

from commonupproad.geometry.circles import circle_centres, circle_cover
from commonupproad.geometry.corners import vehicle_corners
from commonupproad.geometry.obstacles import ObstacleTable, convex_pieces
from commonupproad.scenario import load_task
from commonupproad.scenario.shapes import Circle, Polygon, Rectangle, ShapeGroup
from commonupproad.scenario.task import DynamicObstacle, Occupancy, StaticObstacle

SHARED = Path(__file__).resolve().parents[2].parent / "shared"


def exact_geoms(shape) -> list:
    """(kind, geometry) parts of a shape: circles exactly as (centre point, radius), others as shapely."""
    if isinstance(shape, Circle):
        return [("circle", shapely.Point(shape.center), shape.radius)]
    if isinstance(shape, ShapeGroup):
        return [g for s in shape.shapes for g in exact_geoms(s)]
    return [("poly", shape.to_shapely(), 0.0)]


def occupancies(task, t) -> list:
    shapes = [o.shape for o in task.static_obstacles]
    shapes += [s for s in (o.occupancy_at(t) for o in task.dynamic_obstacles) if s is not None]
    return [g for s in shapes for g in exact_geoms(s)]


def check_table(task, table, corners, t, margin):
    """collide False => every occupancy at t is more than margin away (exact shapes; circles exact)."""
    got = table.collide(corners, t, margin)
    rects = shapely.polygons(corners)
    parts = occupancies(task, t)
    near = np.zeros(len(rects), dtype=bool)
    for kind, g, r in parts:
        d = shapely.distance(rects, g) - r
        near |= d <= margin if margin > 0 else (d <= 0 if kind == "circle" else shapely.intersects(rects, g))
    assert not (near & ~got).any(), "kernel misses a collision"
    return got, near


def _synthetic_task():
    notch = np.array([[0, 0], [6, 0], [6, 4], [3, 1.5], [0, 4]], dtype=float)  # non-convex
    ring = np.column_stack([20 + 5 * np.cos(np.linspace(0, 2 * np.pi, 40, endpoint=False)),
                            5 * np.sin(np.linspace(0, 2 * np.pi, 40, endpoint=False))])  # 40 vertices
    static = (
        StaticObstacle(1, "parkedVehicle", Rectangle(4.5, 1.8, (-10.0, 3.0), 0.4)),
        StaticObstacle(2, "unknown", Circle(1.5, (0.0, -10.0))),
        StaticObstacle(3, "unknown", Polygon(notch)),
        StaticObstacle(4, "unknown", Polygon(ring)),
    )
    occ = tuple(
        Occupancy(t, ShapeGroup((Rectangle(4.0, 2.0, (-20.0 + 2 * t, -3.0), 0.0),
                                 Circle(0.8, (-17.0 + 2 * t, -3.0)))))
        for t in range(0, 10)
    )
    dyn = (DynamicObstacle(10, "car", occ[0].shape, "trajectory", occ),)
    return SimpleNamespace(static_obstacles=static, dynamic_obstacles=dyn)


def test_layout_and_pieces():
    task = _synthetic_task()
    table = ObstacleTable.from_task(task, [0, 5, 5, 12], max_vertices=16)
    assert table.time_steps.tolist() == [0, 5, 12] and table.rows == {0: 0, 5: 1, 12: 2}
    assert table.offsets[0] == 0 and table.offsets[-1] == len(table.polys) == len(table.counts)
    n_static = 1 + 1 + 1 + 3  # the 40-gon hull splits into fan pieces of <= 16 vertices
    assert np.diff(table.offsets).tolist() == [n_static + 2, n_static + 2, n_static]  # no occupancy at 12
    assert table.polys.shape[1:] == (16, 2) and (table.counts >= 3).all() and (table.counts <= 16).all()
    for p, k, c, r in zip(table.polys, table.counts, table.centres, table.radii):
        poly = shapely.Polygon(p[:k])
        assert poly.is_valid and shapely.equals(poly, poly.convex_hull)
        assert (np.hypot(*(p[:k] - c).T) <= r).all()  # bounding circle
    with pytest.raises(KeyError):
        table.collide(np.zeros((1, 4, 2)), 3)


@pytest.mark.parametrize("shape", [
    Rectangle(4.5, 1.8, (1.0, 2.0), 0.7),
    Polygon(np.array([[0, 0], [6, 0], [6, 4], [3, 1.5], [0, 4]], dtype=float)),
    Polygon(np.column_stack([np.cos(np.linspace(0, 6, 50)), np.sin(np.linspace(0, 6, 50))]) * 3),
    ShapeGroup((Rectangle(2.0, 1.0), Circle(0.5, (3.0, 0.0)))),
])
def test_pieces_cover_shape(shape):
    pieces = convex_pieces(shape, 8)
    assert all(len(p) <= 8 for p in pieces)
    union = shapely.union_all([shapely.Polygon(p) for p in pieces])
    for kind, g, r in exact_geoms(shape):
        target = shapely.Point(g).buffer(r, quad_segs=64) if kind == "circle" else g  # inscribed: inside the disc
        assert union.buffer(1e-9).covers(target)


@pytest.mark.parametrize("sides", [3, 8, 16])
def test_circle_piece_apothem(sides):
    (p,) = convex_pieces(Circle(2.0, (5.0, -1.0)), sides)
    poly = shapely.Polygon(p)
    # the disc fits: every edge is at least the radius from the centre
    assert poly.exterior.distance(shapely.Point(5.0, -1.0)) >= 2.0
    assert poly.covers(shapely.Point(5.0, -1.0).buffer(2.0, quad_segs=64))


def test_synthetic_collide_matches_shapes():
    task = _synthetic_task()
    table = ObstacleTable.from_task(task, range(10))
    rng = np.random.default_rng(4)
    n = 3000
    corners = vehicle_corners(rng.uniform(-30, 30, n), rng.uniform(-15, 15, n), rng.uniform(-3, 3, n), 4.5, 1.8)
    for t, margin in [(0, 0.0), (4, 0.0), (9, 0.5), (7, 1.5)]:
        got, near = check_table(task, table, corners, t, margin)
        assert got.any() and (~got).any() and near.any()


def _sample_near_obstacles(task, t, rng, n, spread=4.0):
    parts = occupancies(task, t)
    pts = np.array([shapely.get_coordinates(g.centroid)[0] for _, g, _ in parts])
    k = rng.integers(0, len(pts), n)
    xs = pts[k, 0] + rng.normal(0, spread, n)
    ys = pts[k, 1] + rng.normal(0, spread, n)
    return vehicle_corners(xs, ys, rng.uniform(-np.pi, np.pi, n), task.ego.vehicle.length, task.ego.vehicle.width)


def _exact_for_rectangles(task, table, corners, t, margin, got):
    """With rectangle obstacles only the table is exact: True => within margin (+1e-7)."""
    rects = shapely.polygons(corners)
    parts = occupancies(task, t)
    if not all(kind == "poly" for kind, _, _ in parts):
        return
    d = np.min([shapely.distance(rects, g) for _, g, _ in parts], axis=0)
    assert (d[got] <= margin + 1e-7).all()


@pytest.mark.parametrize("demo", ["overtake", "tjunction"])
def test_demo_collide(demo_dir, demo):
    task = load_task(demo_dir[demo])
    steps = [0, 10, 25]
    table = ObstacleTable.from_task(task, steps)
    rng = np.random.default_rng(2)
    for t in steps:
        corners = _sample_near_obstacles(task, t, rng, 1500)
        for margin in (0.0, 0.5):
            got, near = check_table(task, table, corners, t, margin)
            assert got.any() and (~got).any()
            _exact_for_rectangles(task, table, corners, t, margin, got)


def _shared_file(name: str) -> Path:
    if not SHARED.exists():
        pytest.skip(f"shared scenario corpus not found at {SHARED}")
    for sub in ("paper", "dev"):
        f = SHARED / "scenarios" / sub / f"{name}.xml"
        if f.exists():
            return f
    pytest.skip(f"{name} not in the shared corpus")


@pytest.mark.parametrize("name", ["USA_Lanker-2_23_T-1", "ZAM_Loading_Bay-1_1_T", "ZAM_Tutorial-1_2_T-1"])
def test_real_scenarios_collide(name):
    task = load_task(_shared_file(name))
    steps = sorted({0, task.prediction_horizon // 2, task.prediction_horizon})
    table = ObstacleTable.from_task(task, steps)
    rng = np.random.default_rng(8)
    for t in steps:
        corners = _sample_near_obstacles(task, t, rng, 1000)
        for margin in (0.0, 0.4):
            got, _ = check_table(task, table, corners, t, margin)
            assert got.any() and (~got).any()
            _exact_for_rectangles(task, table, corners, t, margin, got)


def test_collide_circles_is_sound():
    task = _synthetic_task()
    table = ObstacleTable.from_task(task, [3])
    rng = np.random.default_rng(6)
    n = 2000
    xs, ys, th = rng.uniform(-30, 30, n), rng.uniform(-15, 15, n), rng.uniform(-3, 3, n)
    offsets, radius = circle_cover(4.5, 1.8, 3)
    hit = table.collide_circles(circle_centres(xs, ys, th, offsets), radius, 3, 0.0)
    exact, _ = check_table(task, table, vehicle_corners(xs, ys, th, 4.5, 1.8), 3, 0.0)
    assert hit.any() and (~hit).any()
    assert not (exact & ~hit).any()  # circles over-approximate the polygons
    assert math.isfinite(float(table.radii.max()))
