"""Acceptance test: every shared CommonRoad file loads into a PlanningTask that agrees with commonroad-io.

Each check compares the loader's output against commonroad-io's own objects for
the same file (read independently with ``CommonRoadFileReader``), for every
planning problem in the file.  The goal test compares ``Goal.reached`` and
``Goal.reached_many`` with ``GoalRegion.is_reached`` on deterministically
sampled states around the goal's boundaries.

The ``shared_scenario`` argument is parametrized in ``tests/conftest.py``
(one case per file, ids = file names; skipped when ../shared is absent).
"""
from __future__ import annotations

import functools
import math
import warnings
import zlib
from pathlib import Path

import numpy as np
import pytest
import shapely
from commonroad.common.file_reader import CommonRoadFileReader
from commonroad.common.util import AngleInterval as CrAngleInterval
from commonroad.common.util import Interval as CrInterval
from commonroad.geometry import shape as crs
from commonroad.prediction.prediction import SetBasedPrediction, TrajectoryPrediction
from commonroad.scenario.state import CustomState

from commonupproad.scenario import ScenarioError, VehicleState, load_task
from commonupproad.scenario import shapes as sh

TWO_PI = 2.0 * math.pi
SAMPLES_PER_PROBLEM = 60
EXPECTED_SHARED_FILES = 24


# ------------------------------------------------------------------ cached loading
@functools.lru_cache(maxsize=None)
def reference(path: Path):
    """commonroad-io's own objects for ``path``: (scenario, planning problem set)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return CommonRoadFileReader(str(path)).open()


@functools.lru_cache(maxsize=None)
def tasks(path: Path) -> dict:
    """One PlanningTask per planning problem id, each loaded through ``load_task``."""
    _, problems = reference(path)
    return {pid: load_task(path, planning_problem_id=pid) for pid in problems.planning_problem_dict}


def problems_of(path: Path):
    _, problems = reference(path)
    assert problems.planning_problem_dict, f"{path.name}: commonroad-io finds no planning problem"
    return list(problems.planning_problem_dict.items())


# ------------------------------------------------------------------- shape helpers
def assert_same_shape(ours, cr, what: str) -> None:
    """Our shape mirrors commonroad-io's shape ``cr`` (type, pose and size)."""
    if isinstance(cr, crs.Rectangle):
        assert isinstance(ours, sh.Rectangle), f"{what}: {type(ours).__name__} for a Rectangle"
        assert ours.length == pytest.approx(cr.length) and ours.width == pytest.approx(cr.width), what
        np.testing.assert_allclose(ours.center, cr.center, rtol=0, atol=1e-9, err_msg=what)
        assert ours.orientation == pytest.approx(cr.orientation, abs=1e-12), what
        # the corners agree (as a set: the vertex order conventions differ)
        np.testing.assert_allclose(
            sorted(map(tuple, np.round(ours.vertices, 6))), sorted(map(tuple, np.round(cr.vertices[:-1], 6))),
            atol=1e-5, err_msg=what,
        )
    elif isinstance(cr, crs.Circle):
        assert isinstance(ours, sh.Circle), f"{what}: {type(ours).__name__} for a Circle"
        assert ours.radius == pytest.approx(cr.radius), what
        np.testing.assert_allclose(ours.center, cr.center, rtol=0, atol=1e-9, err_msg=what)
    elif isinstance(cr, crs.Polygon):
        assert isinstance(ours, sh.Polygon), f"{what}: {type(ours).__name__} for a Polygon"
        np.testing.assert_allclose(ours.vertices, cr.vertices, rtol=0, atol=1e-9, err_msg=what)
    elif isinstance(cr, crs.ShapeGroup):
        assert isinstance(ours, sh.ShapeGroup), f"{what}: {type(ours).__name__} for a ShapeGroup"
        assert len(ours.shapes) == len(cr.shapes), what
        for k, (o, c) in enumerate(zip(ours.shapes, cr.shapes)):
            assert_same_shape(o, c, f"{what}[{k}]")
    else:  # pragma: no cover - a new commonroad-io shape type
        pytest.fail(f"{what}: unexpected commonroad-io shape {type(cr).__name__}")


def leaf_shapes(cr) -> list:
    return [leaf for s in cr.shapes for leaf in leaf_shapes(s)] if isinstance(cr, crs.ShapeGroup) else [cr]


def shape_centre(cr) -> np.ndarray:
    if isinstance(cr, (crs.Rectangle, crs.Circle)):
        return np.asarray(cr.center, dtype=float)
    return np.array(cr.shapely_object.representative_point().coords[0])


# --------------------------------------------------------------------------- tests
def test_shared_corpus_is_complete(shared_dir):
    files = sorted(shared_dir.glob("scenarios/paper/*.xml")) + sorted(shared_dir.glob("scenarios/dev/*.xml"))
    assert len(files) >= EXPECTED_SHARED_FILES, [f.name for f in files]
    assert {f.parent.name for f in files} == {"paper", "dev"}


def test_road_matches_commonroad(shared_scenario):
    scenario, _ = reference(shared_scenario)
    cr_lanelets = scenario.lanelet_network.lanelets
    for task in tasks(shared_scenario).values():
        road = task.road
        assert len(road.lanelets) == len(cr_lanelets)
        assert [ll.id for ll in road.lanelets] == [int(ll.lanelet_id) for ll in cr_lanelets]
        for cr in cr_lanelets:
            ours = road.lanelet(cr.lanelet_id)
            what = f"lanelet {cr.lanelet_id}"
            assert list(ours.predecessors) == [int(i) for i in cr.predecessor], what
            assert list(ours.successors) == [int(i) for i in cr.successor], what
            assert ours.adjacent_left == cr.adj_left, what
            assert ours.adjacent_right == cr.adj_right, what
            if cr.adj_left is not None:
                assert ours.adjacent_left_same_direction == bool(cr.adj_left_same_direction), what
            else:
                assert ours.adjacent_left_same_direction is None, what
            if cr.adj_right is not None:
                assert ours.adjacent_right_same_direction == bool(cr.adj_right_same_direction), what
            else:
                assert ours.adjacent_right_same_direction is None, what
            assert set(ours.lanelet_types) == {t.value for t in (cr.lanelet_type or ())}, what
            assert len(ours.lanelet_types) == len(cr.lanelet_type or ()), what
            assert ours.line_marking_left == cr.line_marking_left_vertices.value, what
            assert ours.line_marking_right == cr.line_marking_right_vertices.value, what
            np.testing.assert_array_equal(ours.left_vertices, cr.left_vertices, err_msg=what)
            np.testing.assert_array_equal(ours.right_vertices, cr.right_vertices, err_msg=what)
            np.testing.assert_array_equal(ours.center_vertices, cr.center_vertices, err_msg=what)


def test_obstacles_match_commonroad(shared_scenario):
    scenario, _ = reference(shared_scenario)
    for task in tasks(shared_scenario).values():
        # static obstacles: ids, types, shape at the initial pose
        assert len(task.static_obstacles) == len(scenario.static_obstacles)
        assert [o.id for o in task.static_obstacles] == [int(o.obstacle_id) for o in scenario.static_obstacles]
        for ours, cr in zip(task.static_obstacles, scenario.static_obstacles):
            assert ours.obstacle_type == cr.obstacle_type.value, f"static obstacle {cr.obstacle_id}"
            occ = cr.occupancy_at_time(cr.initial_state.time_step)
            assert_same_shape(ours.shape, occ.shape, f"static obstacle {cr.obstacle_id}")

        # dynamic obstacles: ids, types, prediction kind, occupied time steps and shapes
        assert len(task.dynamic_obstacles) == len(scenario.dynamic_obstacles)
        assert [o.id for o in task.dynamic_obstacles] == [int(o.obstacle_id) for o in scenario.dynamic_obstacles]
        for ours, cr in zip(task.dynamic_obstacles, scenario.dynamic_obstacles):
            what = f"dynamic obstacle {cr.obstacle_id}"
            assert ours.obstacle_type == cr.obstacle_type.value, what
            expected_kind = {TrajectoryPrediction: "trajectory", SetBasedPrediction: "set_based"}.get(
                type(cr.prediction), "none"
            )
            assert ours.prediction == expected_kind, what
            assert_same_shape(ours.shape, cr.obstacle_shape, f"{what} reference shape")
            t0 = int(cr.initial_state.time_step)
            tf = int(cr.prediction.final_time_step) if cr.prediction is not None else t0
            expected = {t for t in range(t0, tf + 1) if cr.occupancy_at_time(t) is not None}
            steps = [o.time_step for o in ours.occupancies]
            assert set(steps) == expected, what
            assert steps == sorted(expected), f"{what}: occupancies not sorted/unique"
            assert ours.initial_time_step == t0 and ours.final_time_step == max(expected), what
            # outside the prediction there is no occupancy
            assert ours.occupancy_at(t0 - 1) is None and ours.occupancy_at(tf + 1) is None, what
            for t in sorted(expected):
                assert_same_shape(ours.occupancy_at(t), cr.occupancy_at_time(t).shape, f"{what} at t={t}")
        if scenario.dynamic_obstacles:
            assert task.prediction_horizon == max(
                int(o.prediction.final_time_step) if o.prediction is not None else int(o.initial_state.time_step)
                for o in scenario.dynamic_obstacles
            )


def test_ego_and_goal_match_commonroad(shared_scenario):
    scenario, _ = reference(shared_scenario)
    loaded = tasks(shared_scenario)
    pps = problems_of(shared_scenario)
    assert sorted(loaded) == sorted(pid for pid, _ in pps)
    # the default planning problem is the first one in the file
    assert load_task(shared_scenario).ego.planning_problem_id == pps[0][0]
    for pid, pp in pps:
        task = loaded[pid]
        what = f"planning problem {pid}"
        assert task.ego.planning_problem_id == pid
        assert task.dt == pytest.approx(float(scenario.dt))
        assert task.ego.dt == pytest.approx(float(scenario.dt))
        assert task.scenario_id == str(scenario.scenario_id)
        assert [p.id for p in task.planning_problems] == [p for p, _ in pps]

        # initial state
        s0, cr0 = task.ego.initial_state, pp.initial_state
        assert s0.time_step == int(cr0.time_step), what
        assert s0.position == (float(cr0.position[0]), float(cr0.position[1])), what
        assert s0.orientation == float(cr0.orientation), what
        assert s0.velocity == float(cr0.velocity), what

        # the default vehicle: BMW 320i from commonroad-vehicle-models
        v = task.ego.vehicle
        assert v.vehicle_type == "BMW_320i" and v.vehicle_id == 2
        assert v.length == pytest.approx(4.508) and v.width == pytest.approx(1.61)

        # goal
        goal = pp.goal
        assert len(task.goal.states) == len(goal.state_list), what
        lanelets_of = goal.lanelets_of_goal_position or {}
        for i, (ours, cr) in enumerate(zip(task.goal.states, goal.state_list)):
            gwhat = f"{what} goal state {i}"
            ts = cr.time_step
            start, end = (ts.start, ts.end) if isinstance(ts, CrInterval) else (ts, ts)
            assert (ours.time_step.start, ours.time_step.end) == (start, end), gwhat
            for name in ("velocity", "orientation"):
                mine = getattr(ours, name)
                if cr.has_value(name):
                    ref = getattr(cr, name)
                    r0, r1 = (ref.start, ref.end) if isinstance(ref, (CrInterval, CrAngleInterval)) else (ref, ref)
                    assert mine is not None, f"{gwhat}: {name} missing"
                    assert (mine.start, mine.end) == (pytest.approx(r0), pytest.approx(r1)), f"{gwhat}: {name}"
                else:
                    assert mine is None, f"{gwhat}: spurious {name}"
            assert (ours.position is not None) == cr.has_value("position"), gwhat
            if cr.has_value("position"):
                assert_same_shape(ours.position, cr.position, f"{gwhat} position")
            if i in lanelets_of:
                assert ours.goal_lanelets == tuple(int(x) for x in lanelets_of[i]), gwhat
            else:
                assert ours.goal_lanelets is None, gwhat
        # the goal's position area is a conservative cover of every goal position
        cr_positions = [leaf.shapely_object for gs in goal.state_list if gs.has_value("position")
                        for leaf in leaf_shapes(gs.position)]
        if cr_positions:
            area = task.goal.position_area
            assert area is not None, what
            assert area.buffer(1e-6).covers(shapely.union_all(cr_positions)), what
        else:
            assert task.goal.position_area is None, what


# ----------------------------------------------------------------- goal sampling
def _angle_width(start: float, end: float) -> float:
    d = math.fmod(end - start, TWO_PI)
    return float(np.arctan2(np.sin(d), np.cos(d)))


def _candidates(pp, gs, rng: np.random.Generator) -> dict[str, list]:
    """Candidate values per field for one goal state: inside, at and just beyond its boundaries."""
    ts = gs.time_step
    t0, t1 = (int(ts.start), int(ts.end)) if isinstance(ts, CrInterval) else (int(ts), int(ts))
    times = [t0, t1, t0 - 1, t1 + 1, (t0 + t1) // 2, int(rng.integers(t0, t1 + 1)), max(t1 + 25, 2 * t1)]

    if gs.has_value("position"):
        leaves = leaf_shapes(gs.position)
        centres = [shape_centre(s) for s in leaves]
        area = shapely.union_all([s.shapely_object for s in leaves])
        minx, miny, maxx, maxy = area.bounds
        points = list(centres)
        # uniform in the bounds of the goal area (some inside, some outside)
        points += [np.array([rng.uniform(minx, maxx), rng.uniform(miny, maxy)]) for _ in range(8)]
        # just inside / just outside the boundary of each shape, along rays from its centre
        for s, c in zip(leaves, centres):
            ring = s.shapely_object.exterior
            for frac in rng.uniform(0.0, 1.0, size=3):
                b = np.array(ring.interpolate(frac, normalized=True).coords[0])
                d = b - c
                n = np.linalg.norm(d)
                if n == 0:
                    continue
                d /= n
                points += [b + 1e-3 * d, b - 1e-3 * d]
            if isinstance(s, (crs.Rectangle, crs.Polygon)):
                v = np.asarray(s.vertices, dtype=float)
                points.append(v[0] + 1e-3 * np.sign(v[0] - c))  # just beyond a corner
                points.append(v[1])  # exactly on a corner (the boundary belongs to the shape)
                points.append(0.5 * (v[1] + v[2]))  # on an edge
            elif isinstance(s, crs.Circle):
                points.append(np.asarray(s.center, dtype=float) + [s.radius, 0.0])  # on the circle
        points += [np.array([maxx + 1.0, 0.5 * (miny + maxy)]), np.array([minx - 0.01, miny - 0.01])]
    else:
        p0 = np.asarray(pp.initial_state.position, dtype=float)
        points = [p0, p0 + rng.normal(0.0, 20.0, size=2)]

    if gs.has_value("velocity"):
        v = gs.velocity
        v0, v1 = (float(v.start), float(v.end)) if isinstance(v, CrInterval) else (float(v), float(v))
        velocities = [0.5 * (v0 + v1), v0, v1, v0 - 1e-3, v1 + 1e-3, float(rng.uniform(v0 - 2, v1 + 2))]
    else:
        velocities = [float(pp.initial_state.velocity), float(rng.uniform(0.0, 30.0))]

    if gs.has_value("orientation"):
        o = gs.orientation
        o0, o1 = (float(o.start), float(o.end)) if isinstance(o, CrInterval) else (float(o), float(o))
        mid = o0 + 0.5 * _angle_width(o0, o1)
        orientations = [
            mid, o0, o1, mid + TWO_PI, mid - TWO_PI, o0 + TWO_PI, o1 - TWO_PI,
            o0 - 1e-3, o1 + 1e-3, mid + math.pi, float(rng.uniform(-math.pi, math.pi)),
        ]
    else:
        orientations = [float(pp.initial_state.orientation), float(rng.uniform(-math.pi, math.pi))]

    return {"time": times, "position": points, "velocity": velocities, "orientation": orientations}


def sample_states(pp, seed: int) -> list[tuple[int, float, float, float, float]]:
    """~60 deterministic (time_step, x, y, orientation, velocity) samples for a planning problem.

    For each goal state: a base sample meeting every condition, then one field at a
    time moved to each of its candidates (boundaries, just beyond, +-2 pi, ...), then
    random mixes of candidates of all goal states.
    """
    rng = np.random.default_rng(seed)
    per_state = [_candidates(pp, gs, rng) for gs in pp.goal.state_list]
    samples = []

    def add(t, p, v, o):
        samples.append((int(t), float(p[0]), float(p[1]), float(o), float(v)))

    for cand in per_state:
        base = {k: vals[0] if k != "time" else vals[4] for k, vals in cand.items()}
        add(base["time"], base["position"], base["velocity"], base["orientation"])
        for field, values in cand.items():
            for value in values:
                c = dict(base, **{field: value})
                add(c["time"], c["position"], c["velocity"], c["orientation"])
    while len(samples) < SAMPLES_PER_PROBLEM:
        cand = per_state[int(rng.integers(len(per_state)))]
        pick = {k: vals[int(rng.integers(len(vals)))] for k, vals in cand.items()}
        add(pick["time"], pick["position"], pick["velocity"], pick["orientation"])
    return samples


def test_goal_reached_matches_commonroad(shared_scenario):
    loaded = tasks(shared_scenario)
    for pid, pp in problems_of(shared_scenario):
        goal = loaded[pid].goal
        samples = sample_states(pp, seed=zlib.crc32(f"{shared_scenario.name}/{pid}".encode()))
        assert len(samples) >= SAMPLES_PER_PROBLEM
        expected, ours = [], []
        for t, x, y, o, v in samples:
            state = CustomState(time_step=t, position=np.array([x, y]), orientation=o, velocity=v)
            expected.append(bool(pp.goal.is_reached(state)))
            ours.append(goal.reached(VehicleState(time_step=t, position=(x, y), orientation=o, velocity=v)))
        mismatches = [(s, e) for s, e, r in zip(samples, expected, ours) if e != r]
        assert not mismatches, f"planning problem {pid}: (t, x, y, orientation, velocity), commonroad-io says: " + str(
            mismatches[:5]
        )
        # the samples exercise both outcomes, so the comparison is not vacuous
        assert any(expected) and not all(expected), f"planning problem {pid}: samples all {expected[0]}"

        arr = np.array(samples, dtype=float)
        many = goal.reached_many(arr[:, 0].astype(int), arr[:, 1], arr[:, 2], arr[:, 3], arr[:, 4])
        assert many.shape == (len(samples),) and many.dtype == bool
        bad = [samples[k] for k in np.flatnonzero(many != np.array(expected))]
        assert not bad, f"planning problem {pid}: reached_many disagrees with commonroad-io on {bad[:5]}"


def _centre_vertices_off_road(path: Path, tolerance: float) -> dict[int, list[int]]:
    scenario, _ = reference(path)
    task = next(iter(tasks(path).values()))
    area = task.road.drivable_area
    assert not area.is_empty and area.is_valid
    tolerant = area.buffer(tolerance)
    off = {}
    for ll in scenario.lanelet_network.lanelets:
        inside = shapely.covers(tolerant, shapely.points(np.asarray(ll.center_vertices, dtype=float)))
        if not inside.all():
            off[int(ll.lanelet_id)] = np.flatnonzero(~inside).tolist()
    return off


def test_drivable_area_covers_centre_lines(shared_scenario):
    """Within the documented bound: the closing moves the road boundary by at most its tolerance."""
    task = next(iter(tasks(shared_scenario).values()))
    off = _centre_vertices_off_road(shared_scenario, task.road.closing_tolerance)
    assert not off, f"lanelet id -> indices of centre vertices off the drivable area: {off}"


def test_drivable_area_covers_centre_lines_tightly(shared_scenario, request):
    """Every lanelet centre vertex is on the drivable area up to 1e-6 m."""
    off = _centre_vertices_off_road(shared_scenario, 1e-6)
    assert not off, f"lanelet id -> indices of centre vertices off the drivable area: {off}"


def test_unknown_planning_problem_raises(shared_scenario):
    ids = [pid for pid, _ in problems_of(shared_scenario)]
    unknown = max(ids) + 1000
    with pytest.raises(ScenarioError, match=f"no planning problem with id {unknown}"):
        load_task(shared_scenario, planning_problem_id=unknown)
