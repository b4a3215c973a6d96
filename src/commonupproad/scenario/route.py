"""A route towards the goal from commonroad-route-planner: guidance for the planner's DP cost.

:func:`plan_route` asks commonroad-route-planner (``RoutePlanner`` for the
lanelet sequences, ``ReferencePathPlanner`` for the shortest reference path
with the fewest lane changes) and keeps what the cost needs: the reference
polyline, its arc length and the arc-length interval in which the path runs
through the goal's position area.  :meth:`Route.progress` measures the
remaining distance *along the route* to that interval and the lateral offset
from the path, vectorised over states (shapely's ``line_locate_point``).

The route is guidance only: it never decides safety.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Optional

import numpy as np
import shapely

from ..errors import ArgumentError
from .task import PlanningTask

REGULAR, SURVIVAL = "regular", "survival"
#: tolerance (m) of the reference path's simplification
SIMPLIFY_TOLERANCE = 0.02


@dataclass(frozen=True, eq=False)
class Route:
    """A reference path; ``goal_s`` is the arc-length interval of the path inside the goal area."""

    lanelet_ids: tuple[int, ...]
    path: np.ndarray  # (M, 2)
    kind: str  # "regular" (ends on a goal lanelet) or "survival" (no goal lanelet found)
    goal_s: Optional[tuple[float, float]]

    def __post_init__(self) -> None:
        line = shapely.LineString(self.path)
        shapely.prepare(line)
        object.__setattr__(self, "line", line)

    @property
    def length(self) -> float:
        return float(self.line.length)

    def locate(self, xs, ys) -> tuple[np.ndarray, np.ndarray]:
        """(arc length of the nearest path point, distance from the path) of points, vectorised.

        The same as shapely's ``line_locate_point`` and ``distance`` on the path (:func:`locate_on_polyline`),
        but only the segments that can be nearest to some point are measured: a stage's states lie within a
        few tens of metres, and a route may be kilometres long."""
        shape = np.shape(xs)
        s, lat = locate_on_polyline(self.path, np.ravel(np.asarray(xs, float)), np.ravel(np.asarray(ys, float)))
        return s.reshape(shape), lat.reshape(shape)

    def advisory_speed(self, s, lateral: float = 4.0, decel: float = 3.0, window: float = 5.0) -> np.ndarray:
        """Speed (m/s) along the route at arc lengths ``s`` that keeps the lateral acceleration on the path's
        curvature within ``lateral`` m/s^2 and slows down for curves ahead at ``decel`` m/s^2.

        The curvature is the heading change of the path resampled at 1 m over ``2 window`` m; the profile
        ``sqrt(lateral / kappa)`` is made reachable by braking backwards from every point.  Guidance only.
        """
        key = (float(lateral), float(decel), float(window))
        cache = self.__dict__.setdefault("_profiles", {})
        if key not in cache:
            cache[key] = _speed_profile(self.line, *key)
        grid, v = cache[key]
        return np.interp(np.asarray(s, float), grid, v)

    def curvature(self, s, window: float = 2.0) -> np.ndarray:
        """Signed curvature (1/m, left turns positive) of the path at arc lengths ``s``: the heading change of
        the path resampled at 0.5 m over ``2 window`` m, divided by that length.  Guidance only."""
        key = float(window)
        cache = self.__dict__.setdefault("_curvatures", {})
        if key not in cache:
            cache[key] = _curvature_profile(self.line, key)
        grid, kappa = cache[key]
        return np.interp(np.asarray(s, float), grid, kappa)

    def min_time(self, s_from: float, s_to: float, v0: float, lateral: float, accel: float,
                 decel: float = 3.0) -> float:
        """Seconds to drive from arc length ``s_from`` at speed ``v0`` to ``s_to`` at most at the advisory speed
        (``lateral``, ``decel``), accelerating at most at ``accel`` m/s^2 (guidance: how tight a schedule is)."""
        if s_to <= s_from:
            return 0.0
        s = np.arange(float(s_from), float(s_to), 0.25)
        v = self.advisory_speed(s, lateral=lateral, decel=decel)
        v[0] = min(v[0], max(float(v0), 0.0))
        for i in range(1, len(v)):
            v[i] = min(v[i], math.sqrt(v[i - 1] ** 2 + 2.0 * accel * 0.25))
        return float(np.sum(0.25 / np.maximum(v, 0.25)))

    def remaining(self, s: np.ndarray) -> np.ndarray:
        """Distance along the route from arc length ``s`` to the goal interval (0 inside; past it counts)."""
        if self.goal_s is None:
            return np.maximum(self.length - s, 0.0)
        lo, hi = self.goal_s
        return np.maximum(lo - s, 0.0) + np.maximum(s - hi, 0.0)

    def remaining_exit(self, s: np.ndarray, depth: Optional[float] = None) -> np.ndarray:
        """Distance along the route from arc length ``s`` to the end of the goal interval (0 past it).

        With ``depth`` (m), to the point ``depth`` into the goal interval instead (at most its end).
        """
        if self.goal_s is None:
            end = self.length
        else:
            lo, hi = self.goal_s
            end = hi if depth is None else min(hi, lo + max(float(depth), 0.0))
        return np.maximum(end - np.asarray(s, float), 0.0)


def locate_on_polyline(path: np.ndarray, x: np.ndarray, y: np.ndarray, seed: float = 2.0,
                       chunk: int = 4_000_000) -> tuple[np.ndarray, np.ndarray]:
    """(arc length of the nearest point of the polyline ``path`` (M, 2), distance to it) of the points ``x, y``.

    Exact: a segment whose bounding box is farther from the points' bounding box than the largest distance
    found among the nearer segments cannot be nearest to any point, so at most two passes over the candidate
    segments are made (first those within ``seed`` m of the points' box).  Ties go to the first segment, as in
    shapely's ``line_locate_point``; the plain reference is shapely itself (see the tests)."""
    path = np.asarray(path, float)
    x, y = np.asarray(x, float), np.asarray(y, float)
    n = len(x)
    if n == 0:
        return np.zeros(0), np.zeros(0)
    a, b = path[:-1], path[1:]
    d = b - a
    seg_len = np.hypot(d[:, 0], d[:, 1])
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    lo_x, hi_x, lo_y, hi_y = x.min(), x.max(), y.min(), y.max()
    gap_x = np.maximum(np.maximum(np.minimum(a[:, 0], b[:, 0]) - hi_x, lo_x - np.maximum(a[:, 0], b[:, 0])), 0.0)
    gap_y = np.maximum(np.maximum(np.minimum(a[:, 1], b[:, 1]) - hi_y, lo_y - np.maximum(a[:, 1], b[:, 1])), 0.0)
    bound = np.hypot(gap_x, gap_y)  # no point is nearer to the segment than this
    len2 = np.maximum(seg_len * seg_len, 1e-300)

    def nearest(cand: np.ndarray):
        best_d2 = np.full(n, np.inf)
        best_s = np.zeros(n)
        per = max(1, chunk // max(n, 1))
        for lo in range(0, len(cand), per):
            j = cand[lo: lo + per]
            px = x[:, None] - a[j, 0][None, :]
            py = y[:, None] - a[j, 1][None, :]
            t = np.clip((px * d[j, 0] + py * d[j, 1]) / len2[j], 0.0, 1.0)
            ex = px - t * d[j, 0]
            ey = py - t * d[j, 1]
            d2 = ex * ex + ey * ey
            k = np.argmin(d2, axis=1)
            rows = np.arange(n)
            got = d2[rows, k]
            better = got < best_d2
            best_d2[better] = got[better]
            best_s[better] = cum[j[k[better]]] + t[rows, k][better] * seg_len[j[k[better]]]
        return best_s, np.sqrt(best_d2)

    cand = np.flatnonzero(bound <= seed)
    s, lat = nearest(cand) if len(cand) else (np.zeros(n), np.full(n, np.inf))
    reach = float(lat.max())
    if not reach <= seed:
        s, lat = nearest(np.flatnonzero(bound <= reach) if np.isfinite(reach) else np.arange(len(a)))
    return s, lat


def _speed_profile(line: shapely.LineString, lateral: float, decel: float, window: float):
    """(arc lengths, advisory speeds) at 1 m along ``line``: see :meth:`Route.advisory_speed`."""
    n = max(int(np.ceil(line.length)), 1)
    grid = np.linspace(0.0, line.length, n + 1)
    pts = shapely.get_coordinates(shapely.line_interpolate_point(line, grid))
    seg = np.diff(pts, axis=0)
    heading = np.unwrap(np.arctan2(seg[:, 1], seg[:, 0]))
    heading = np.append(heading, heading[-1])
    ds = grid[1] - grid[0] if n else 1.0
    w = max(int(round(window / max(ds, 1e-9))), 1)
    idx = np.arange(len(grid))
    lo, hi = np.clip(idx - w, 0, len(grid) - 1), np.clip(idx + w, 0, len(grid) - 1)
    span = np.maximum(grid[hi] - grid[lo], 1e-9)
    kappa = np.abs(heading[hi] - heading[lo]) / span
    v = np.sqrt(lateral / np.maximum(kappa, 1e-6))
    for i in range(len(v) - 2, -1, -1):  # reachable by braking at decel towards every later point
        v[i] = min(v[i], np.sqrt(v[i + 1] ** 2 + 2.0 * decel * (grid[i + 1] - grid[i])))
    return grid, v


def _curvature_profile(line: shapely.LineString, window: float, step: float = 0.5):
    """(arc lengths, signed curvatures) at ``step`` m along ``line``: see :meth:`Route.curvature`."""
    n = max(int(np.ceil(line.length / step)), 1)
    grid = np.linspace(0.0, line.length, n + 1)
    pts = shapely.get_coordinates(shapely.line_interpolate_point(line, grid))
    seg = np.diff(pts, axis=0)
    heading = np.unwrap(np.arctan2(seg[:, 1], seg[:, 0]))
    heading = np.append(heading, heading[-1])
    w = max(int(round(window / max(grid[1] - grid[0], 1e-9))), 1)
    idx = np.arange(len(grid))
    lo, hi = np.clip(idx - w, 0, len(grid) - 1), np.clip(idx + w, 0, len(grid) - 1)
    span = np.maximum(grid[hi] - grid[lo], 1e-9)
    return grid, (heading[hi] - heading[lo]) / span


def goal_interval(path: np.ndarray, area: Optional[shapely.Geometry], margin: float = 0.5) -> Optional[tuple[float, float]]:
    """Arc-length interval where the polyline runs inside ``area``, shrunk by ``margin`` (m) at both ends."""
    if area is None:
        return None
    line = shapely.LineString(path)
    inside = line.intersection(area)
    if inside.is_empty:
        return None
    coords = np.concatenate([np.asarray(g.coords) for g in getattr(inside, "geoms", [inside]) if not g.is_empty
                             and g.geom_type in ("LineString", "Point")] or [np.zeros((0, 2))])
    if len(coords) == 0:
        return None
    s = shapely.line_locate_point(line, shapely.points(coords))
    lo, hi = float(s.min()), float(s.max())
    if hi - lo > 2 * margin:
        lo, hi = lo + margin, hi - margin
    else:
        lo = hi = 0.5 * (lo + hi)
    return lo, hi


def plan_route(scenario, planning_problem, task: Optional[PlanningTask] = None) -> Route:
    """The shortest route (fewest lane changes) of commonroad-route-planner for one planning problem.

    ``task`` supplies the goal area (the loader's union of goal shapes); without it the
    planning problem's goal shapes are used.  Raises ``ValueError`` if the route planner finds none.
    """
    from .._route_planner import planners

    RoutePlanner, ReferencePathPlanner = planners()  # its picture module only if it draws one

    quiet = logging.ERROR
    routes = RoutePlanner(scenario.lanelet_network, planning_problem, scenario=scenario,
                          logging_level=quiet).plan_routes()
    ref = ReferencePathPlanner(scenario.lanelet_network, planning_problem, routes,
                               logging_level=quiet).plan_shortest_reference_path(
        retrieve_shortest=True, consider_least_lance_changes=True)
    path = np.asarray(ref.reference_path, dtype=float)[:, :2]
    keep = np.concatenate([[True], np.hypot(*np.diff(path, axis=0).T) > 1e-9])  # no zero-length segments
    path = path[keep]
    if len(path) > 2:  # the planner's points are ~0.1 m apart: keep the shape within 2 cm, drop the rest
        path = np.asarray(shapely.simplify(shapely.LineString(path), SIMPLIFY_TOLERANCE).coords)
    if len(path) < 2:
        raise ArgumentError("the route planner returned a degenerate reference path")
    area = task.goal.position_area if task is not None else _goal_area(planning_problem)
    kind = SURVIVAL if getattr(ref, "type_of_reference_path", None) is not None and \
        str(getattr(ref.type_of_reference_path, "value", "")) == SURVIVAL else REGULAR
    return Route(tuple(int(i) for i in ref.lanelet_ids), path, kind, goal_interval(path, area))


def _goal_area(planning_problem) -> Optional[shapely.Geometry]:
    from . import shapes as sh

    parts = [sh.from_commonroad(s.position).to_shapely() for s in planning_problem.goal.state_list
             if s.has_value("position")]
    return shapely.union_all(parts) if parts else None


def route_for_file(path, planning_problem_id: Optional[int] = None, task: Optional[PlanningTask] = None) -> Route:
    """:func:`plan_route` for a CommonRoad file and one of its planning problems (the first by default)."""
    from .loader import read_scenario

    scenario, problems = read_scenario(path)
    pid = planning_problem_id if planning_problem_id is not None else (
        task.ego.planning_problem_id if task is not None else next(iter(problems.planning_problem_dict)))
    return plan_route(scenario, problems.planning_problem_dict[pid], task)
