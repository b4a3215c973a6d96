"""SAT rectangle/convex-polygon kernels vs shapely; circle covers; the paper's UPPAAL circle scheme."""
from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from commonupproad.geometry.circles import (
    THRESHOLD,
    circle_centres,
    circle_cover,
    circles_collide,
    paper_check_collision,
    paper_circle_centres,
    paper_circle_radius,
    paper_min_centre_distance,
)
from commonupproad.geometry.circles import _round as uppaal_round
from commonupproad.geometry.corners import vehicle_corners
from commonupproad.geometry.sat import SAT_TOL, convex_distance, convex_overlap, rects_collide

finite = dict(allow_nan=False, allow_infinity=False)


def random_convex(rng, centre, size, k_max=16):
    while True:
        pts = centre + rng.normal(0, size, (int(rng.integers(3, 12)), 2))
        hull = shapely.MultiPoint(pts).convex_hull
        if isinstance(hull, shapely.Polygon) and hull.area > 1e-3:
            xy = np.asarray(hull.exterior.coords)[:-1]  # clockwise or not: the kernel does not care
            if len(xy) <= k_max:
                return xy


def rect(x, y, th, length, width):
    return vehicle_corners(np.array([x]), np.array([y]), np.array([th]), length, width)[0]


def check_pair(r, poly, margin):
    """Soundness (False => distance > margin) and exactness (True => distance <= margin + 1e-7)."""
    got = convex_overlap(r, poly, len(poly), margin)
    a, b = shapely.Polygon(r), shapely.Polygon(poly)
    d = a.distance(b)
    if not got:
        assert d > margin, (d, margin)
        assert not a.intersects(b)
    else:
        assert d <= margin + 1e-7, (d, margin)
    if a.intersects(b):
        assert got
    assert abs(convex_distance(r, poly, len(poly)) - d) < 1e-7
    return got


# ----------------------------------------------------------------------------- SAT
def test_sat_seeded_random_pairs():
    rng = np.random.default_rng(3)
    seen = {m: set() for m in (0.0, 0.3, 2.0)}
    for _ in range(3000):
        poly = random_convex(rng, rng.uniform(-5, 5, 2), rng.uniform(0.3, 3))
        r = rect(*rng.uniform(-8, 8, 2), rng.uniform(-4, 4), rng.uniform(0.5, 6), rng.uniform(0.3, 3))
        for m in seen:
            seen[m].add(bool(check_pair(r, poly, m)))
    assert all(s == {True, False} for s in seen.values())


def test_sat_hypothesis():
    seen = set()

    @settings(max_examples=400, deadline=None)
    @given(
        seed=st.integers(0, 2**32 - 1), x=st.floats(-10, 10, **finite), y=st.floats(-10, 10, **finite),
        th=st.floats(-7, 7, **finite), length=st.floats(0.1, 8, **finite), width=st.floats(0.1, 3, **finite),
        margin=st.one_of(st.just(0.0), st.floats(0.0, 3.0, **finite)),
    )
    def one(seed, x, y, th, length, width, margin):
        rng = np.random.default_rng(seed)
        poly = random_convex(rng, np.zeros(2), rng.uniform(0.2, 4))
        seen.add(bool(check_pair(rect(x, y, th, length, width), poly, margin)))

    one()
    assert seen == {True, False}


def test_sat_touching_counts_as_collision():
    a = rect(0, 0, 0, 2, 2)
    b = rect(2, 0, 0, 2, 2)  # shares an edge
    assert convex_overlap(a, b, 4, 0.0)
    c = rect(2 + 1e-3, 0, 0, 2, 2)
    assert not convex_overlap(a, c, 4, 0.0)
    assert convex_overlap(a, c, 4, 1e-3)  # distance == margin: within tolerance, a collision
    assert not convex_overlap(a, c, 4, 1e-3 - 10 * SAT_TOL)
    # corner to corner: the axis gap (0.5) understates the distance (0.5 * sqrt 2), decided exactly
    d = rect(2.5, 2.5, 0, 2, 2)
    assert not convex_overlap(a, d, 4, 0.6) and convex_overlap(a, d, 4, 0.75)


def test_rects_collide_matches_double_loop_and_ignores_padding():
    rng = np.random.default_rng(5)
    k = 16
    m = 40
    polys = np.full((m, k, 2), 1e6)  # padding rows far away: must be ignored
    counts = np.zeros(m, dtype=np.int64)
    for j in range(m):
        p = random_convex(rng, rng.uniform(-30, 30, 2), rng.uniform(0.3, 2.5), k)
        polys[j, :len(p)] = p
        counts[j] = len(p)
    counts[3] = 0  # an absent polygon
    n = 1500
    corners = vehicle_corners(rng.uniform(-32, 32, n), rng.uniform(-32, 32, n), rng.uniform(-3, 3, n), 4.5, 1.8)
    for margin in (0.0, 0.5):
        got = rects_collide(corners, polys, counts, margin)
        ref = np.array([any(convex_overlap(corners[i], polys[j], counts[j], margin) for j in range(m) if counts[j])
                        for i in range(n)])
        np.testing.assert_array_equal(got, ref)
        assert got.any() and (~got).any()
        # and against shapely directly
        rp = shapely.polygons(corners)
        obs = shapely.union_all([shapely.Polygon(polys[j, :counts[j]]) for j in range(m) if counts[j]])
        near = shapely.dwithin(rp, obs, margin) if margin > 0 else shapely.intersects(rp, obs)
        assert not (near & ~got).any()
    assert not rects_collide(corners, polys[:0], counts[:0], 0.0).any()


# ----------------------------------------------------------------------------- circle cover
def _disc(c, r, quad_segs=16):
    """A polygon containing the disc (circumscribed, apothem >= r)."""
    n = 4 * quad_segs
    return shapely.Point(c).buffer(r / math.cos(math.pi / n) + 1e-9, quad_segs=quad_segs)


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
def test_circle_cover_covers_rectangle(n):
    rng = np.random.default_rng(n)
    for _ in range(20):
        length, width = rng.uniform(0.5, 12), rng.uniform(0.3, 3)
        x, y, th = rng.uniform(-50, 50), rng.uniform(-50, 50), rng.uniform(-4, 4)
        offsets, radius = circle_cover(length, width, n)
        assert offsets.shape == (n,)
        centres = circle_centres(np.array([x]), np.array([y]), np.array([th]), offsets)[0]
        box = shapely.Polygon(rect(x, y, th, length, width))
        union = shapely.union_all([_disc(c, radius) for c in centres])
        assert union.buffer(1e-9).covers(box)
        # tight: 1 % smaller circles leave a corner uncovered
        smaller = shapely.union_all([shapely.Point(c).buffer(0.99 * radius, quad_segs=64) for c in centres])
        assert not smaller.covers(box)


def test_circle_cover_rejects_bad_input():
    with pytest.raises(ValueError):
        circle_cover(4.5, 1.8, 0)
    with pytest.raises(ValueError):
        circle_cover(-1.0, 1.8, 2)


def _circles_ref(centres, radius, obs, radii, margin):
    out = []
    for i in range(len(centres)):
        hit = False
        for j in range(len(obs)):
            for a in centres[i]:
                for b in obs[j]:
                    hit |= math.hypot(a[0] - b[0], a[1] - b[1]) < radius + radii[j] + margin
        out.append(hit)
    return np.array(out, dtype=bool)


def test_circles_collide_matches_double_loop():
    rng = np.random.default_rng(9)
    n, m = 300, 25
    offsets, radius = circle_cover(4.5, 1.8, 3)
    centres = circle_centres(rng.uniform(-20, 20, n), rng.uniform(-20, 20, n), rng.uniform(-3, 3, n), offsets)
    obs = circle_centres(rng.uniform(-20, 20, m), rng.uniform(-20, 20, m), rng.uniform(-3, 3, m), offsets[[0, 2]])
    radii = rng.uniform(0.2, 1.5, m)
    for margin in (0.0, 0.7):
        got = circles_collide(centres, radius, obs, radii, margin)
        np.testing.assert_array_equal(got, _circles_ref(centres, radius, obs, radii, margin))
        assert got.any() and (~got).any()


def test_circle_cover_collision_is_sound_for_rectangles():
    """Covering circles that do not collide imply rectangles that do not collide."""
    rng = np.random.default_rng(10)
    n = 2000
    offsets, radius = circle_cover(4.5, 1.8, 3)
    s = rng.uniform(-12, 12, (n, 2, 3))
    ca = circle_centres(s[:, 0, 0], s[:, 0, 1], s[:, 0, 2], offsets)
    cb = circle_centres(s[:, 1, 0], s[:, 1, 1], s[:, 1, 2], offsets)
    ra = shapely.polygons(vehicle_corners(s[:, 0, 0].copy(), s[:, 0, 1].copy(), s[:, 0, 2].copy(), 4.5, 1.8))
    rb = shapely.polygons(vehicle_corners(s[:, 1, 0].copy(), s[:, 1, 1].copy(), s[:, 1, 2].copy(), 4.5, 1.8))
    free = np.array([not circles_collide(ca[i:i + 1], radius, cb[i:i + 1], np.array([radius]), 0.0)[0]
                     for i in range(n)])
    assert free.any() and (~free).any()
    assert not shapely.intersects(ra[free], rb[free]).any()


# ----------------------------------------------------------------------------- the paper's scheme
def _fint(x: float) -> int:
    return int(x)  # C cast: toward zero


def _c_round(x: float) -> float:
    return float(math.floor(x + 0.5)) if x >= 0 else -float(math.floor(-x + 0.5))


def _i2d(i: int) -> float:
    return i / 100.0


def _d2i(x: float) -> int:
    return _fint(x * 100.0)


def ref_radius(ego_length: int, ego_width: int) -> int:
    length, width = _i2d(ego_length), _i2d(ego_width)
    if length <= 0 or width <= 0:
        return -1
    if abs(length) < 1e-6 and abs(width) < 1e-6:
        return 0
    square_length = length / 3.0
    diagonal_square = math.sqrt(pow(square_length / 2.0, 2) + pow(width / 2.0, 2))
    approx_radius = _c_round(diagonal_square * 10.0) / 10.0 + 0.1
    return _d2i(approx_radius)


def ref_centres(x: int, y: int, o: int, length: int, width: int):
    disc_radius = _i2d(ref_radius(length, width))
    distance_centers = disc_radius / 2.0
    cx, cy = _i2d(x), _i2d(y)
    return [
        (_d2i(cx + (distance_centers / 2.0) * math.cos(_i2d(o))), _d2i(cy + (distance_centers / 2.0) * math.sin(_i2d(o)))),
        (_d2i(cx - (distance_centers / 2.0) * math.cos(_i2d(o))), _d2i(cy - (distance_centers / 2.0) * math.sin(_i2d(o)))),
    ]


def ref_check_collision(r1, r2, dis_thres: int) -> bool:
    a, b = ref_centres(*r1), ref_centres(*r2)
    min_dis = min(math.sqrt(pow(p[0] - q[0], 2) + pow(p[1] - q[1], 2)) for p in a for q in b)
    return dis_thres > min_dis


def test_uppaal_rounding_helpers():
    assert [uppaal_round(v) for v in (2.5, -2.5, 0.49999999999999994, 1.4999, -0.5, 0.0)] == [3, -3, 0, 1, -1, 0]


def test_paper_radius_hand_checked():
    # 4.5 x 1.8 m: sqrt(0.75^2 + 0.9^2) = 1.1715 -> round(11.715) / 10 + 0.1 = 1.3 m
    assert paper_circle_radius(450, 180) == 130
    # 5 x 2 m: sqrt(0.8333^2 + 1) = 1.3017 -> 1.3 + 0.1 = 1.4 m
    assert paper_circle_radius(500, 200) == 140
    # 1.8 x 1.2 m: sqrt(0.3^2 + 0.6^2) = 0.6708 -> 0.7 + 0.1 = 0.7999999999999999, whose product
    # with 100 rounds to exactly 80.0: fint gives 80 cm (radii are whole decimetres for cars)
    assert paper_circle_radius(180, 120) == 80
    # 3.0 x 0.5 m: sqrt(0.5^2 + 0.25^2) = 0.559 -> round(5.59) = 6 -> 0.6 + 0.1 = 0.7 m
    assert paper_circle_radius(300, 50) == 70
    assert paper_circle_radius(0, 180) == -1 and paper_circle_radius(450, -5) == -1


def test_paper_centres_hand_checked():
    # offset = (1.3 / 2) / 2 = 0.325 m; 10.325 * 100 = 1032.4999.. -> 1032, 9.675 * 100 -> 967
    np.testing.assert_array_equal(paper_circle_centres(1000, 500, 0, 450, 180), [[1032, 500], [967, 500]])
    # toward zero on negative coordinates
    np.testing.assert_array_equal(paper_circle_centres(-1000, -500, 0, 450, 180), [[-967, -500], [-1032, -500]])
    # 1.57 rad: cos = 0.0008 -> front x 1000.026 -> 1000, rear x 999.97 -> 999 (truncation)
    np.testing.assert_array_equal(paper_circle_centres(1000, 500, 157, 450, 180), [[1000, 532], [999, 467]])


def test_paper_check_collision_hand_checked():
    car = (450, 180)
    # 300 cm apart on a line: centres 32 / -32 and 332 / 267 -> closest 235 cm >= 200: no collision
    assert paper_min_centre_distance(0, 0, 0, *car, 300, 0, 0, *car) == 235.0
    assert not paper_check_collision(0, 0, 0, *car, 300, 0, 0, *car)
    # 250 cm apart: 217 - 32 = 185 cm < 200: collision
    assert paper_check_collision(0, 0, 0, *car, 250, 0, 0, *car, THRESHOLD)
    # the threshold is strict and independent of the radius
    assert not paper_check_collision(0, 0, 0, *car, 250, 0, 0, *car, 185)
    assert paper_check_collision(0, 0, 0, *car, 250, 0, 0, *car, 186)


def test_paper_scheme_matches_transcription():
    rng = np.random.default_rng(21)
    for _ in range(2000):
        r1 = (int(rng.integers(-20000, 20000)), int(rng.integers(-20000, 20000)), int(rng.integers(-628, 629)),
              int(rng.integers(100, 1200)), int(rng.integers(50, 300)))
        r2 = (r1[0] + int(rng.integers(-600, 600)), r1[1] + int(rng.integers(-600, 600)),
              int(rng.integers(-628, 629)), int(rng.integers(100, 1200)), int(rng.integers(50, 300)))
        assert paper_circle_radius(r1[3], r1[4]) == ref_radius(r1[3], r1[4])
        np.testing.assert_array_equal(paper_circle_centres(*r1), ref_centres(*r1))
        assert paper_check_collision(*r1, *r2) == ref_check_collision(r1, r2, THRESHOLD)


def test_paper_circles_do_not_cover_the_vehicle():
    """A documented caveat: the paper's two circles leave the car's ends uncovered."""
    c = paper_circle_centres(0, 0, 0, 450, 180) / 100.0
    r = paper_circle_radius(450, 180) / 100.0
    union = shapely.union_all([shapely.Point(p).buffer(r, quad_segs=64) for p in c])
    box = shapely.box(-2.25, -0.9, 2.25, 0.9)
    assert not union.covers(box)
    assert union.intersection(box).area < 0.95 * box.area
