"""offroad and collide for batches of ego poses, on the numba geometry kernels.

* offroad: the ego rectangle is not covered by the drivable area (RoadIndex).
* collide, by ``options.collision``:
  - ``exact``: separating-axis test of the ego rectangle against every
    obstacle's convex occupancy at that time step, within ``safety_margin``;
  - ``circles``: CommonRoad-style circle cover of the ego (3 circles) against
    the obstacles' bounding circles, within ``safety_margin``;
  - ``centre-distance`` (``paper``): the paper's two approximation circles per vehicle and its
    threshold on the distance of their centres (``circle_threshold``, 2 m).
Nondeterministic opponents are not in the obstacle table; their rectangles
come with the state and are tested pairwise.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Iterable, Optional

import numpy as np
from numba import njit, prange

from ..geometry.circles import paper_check_collision, paper_circle_centres, paper_circle_radius
from ..geometry.corners import vehicle_corners
from ..geometry.sat import convex_overlap
from ..scenario.shapes import Rectangle
from ..scenario.task import PlanningTask
from .options import GameOptions

EGO_CIRCLES = 3


class Predicates:
    def __init__(self, task: PlanningTask, options: GameOptions, time_steps: Iterable[int],
                 exclude_ids: set[int] = frozenset()):
        from ..geometry.obstacles import ObstacleTable
        from ..geometry.road_index import RoadIndex

        veh = task.ego.vehicle
        self.length, self.width = veh.length, veh.width
        self.mode = options.collision
        self.margin = float(options.safety_margin)
        self.threshold = float(options.circle_threshold)
        self.road = RoadIndex.from_area(task.road.drivable_area)
        others = tuple(o for o in task.dynamic_obstacles if o.id not in exclude_ids)
        replay_task = dataclasses.replace(task, dynamic_obstacles=others)
        steps = list(time_steps)
        self.table = ObstacleTable.from_task(replay_task, steps)
        self.swept = None
        if options.time == "continuous":
            from ..geometry.obstacles import SweptObstacleTable

            self.swept = SweptObstacleTable.from_task(replay_task, steps)
        if self.mode == "centre-distance":
            self._paper_rects = _paper_obstacle_rects(replay_task, steps)
        from ..geometry.circles import circle_cover

        self._cover_offsets, self._cover_radius = circle_cover(self.length, self.width, EGO_CIRCLES)

    # ---------------------------------------------------------------- ego only
    def corners(self, x, y, th) -> np.ndarray:
        return vehicle_corners(np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(y, dtype=float),
                               np.ascontiguousarray(th, dtype=float), self.length, self.width)

    def offroad(self, corners: np.ndarray) -> np.ndarray:
        return ~self.road.on_road(corners)

    def collide_obstacles(self, x, y, th, corners, time_step: int) -> np.ndarray:
        if self.mode == "exact":
            if self.swept is not None:  # continuous time: the swept areas' kernel, so no second one compiles
                return rects_collide_by_swept_kernel(corners, *self.table.slice(time_step), self.margin)
            return self.table.collide(corners, time_step, self.margin)
        if self.mode == "circles":
            return self.table.collide_circles(self._ego_circles(x, y, th), self._cover_radius, time_step,
                                              self.margin)
        rects = self._paper_rects.get(time_step)
        if rects is None or len(rects) == 0:
            return np.zeros(len(x), dtype=bool)
        # the paper's model tests the ego against every obstacle with its two circles
        return _paper_collide(np.ascontiguousarray(x), np.ascontiguousarray(y), np.ascontiguousarray(th),
                              self.length, self.width, rects, self.threshold)

    def swept_unsafe(self, c0: np.ndarray, c1: np.ndarray, inflate: np.ndarray, time_step: Optional[int]):
        """(offroad, collide) of the ego's swept areas over [time_step, time_step + 1]: rectangles c0 -> c1
        (each (N, 4, 2)) with chord-deviation bounds ``inflate`` (N,), against the swept obstacles and the
        road (``geometry.swept``).  ``time_step`` None: against the road only (collide all False)."""
        from ..geometry.swept_batch import swept_unsafe_batch

        c0, c1 = np.ascontiguousarray(c0, dtype=float), np.ascontiguousarray(c1, dtype=float)
        inflate = np.array(np.broadcast_to(inflate, (len(c0),)), dtype=float)  # writable: one compiled signature
        r = self.road
        road = (r.bounds, r.x0, r.y0, r.cell, r.nx, r.ny, r.state, r.cell_ptr, r.cell_segs, r.segments, r.tol)
        if time_step is None:
            polys, counts, grow = self.swept.polys[:0], self.swept.counts[:0], self.swept.inflate[:0]
        else:
            polys, counts, grow = self.swept.slice(time_step)
        return swept_unsafe_batch(c0, c1, inflate, road, polys, counts, grow, float(self.margin))

    def _ego_circles(self, x, y, th) -> np.ndarray:
        c, s = np.cos(th), np.sin(th)
        off = self._cover_offsets
        return np.stack([x[:, None] + c[:, None] * off[None, :], y[:, None] + s[:, None] * off[None, :]], axis=-1)

    # ------------------------------------------------------- with opponents
    def unsafe(self, x, y, th, time_step: int, opponent_corners: Optional[list] = None):
        """(offroad, collide) for flat arrays of ego poses; opponents given per state as (N, 4, 2)."""
        x, y, th = (np.ascontiguousarray(np.ravel(a), dtype=float) for a in (x, y, th))
        corners = self.corners(x, y, th)
        off = self.offroad(corners)
        col = self.collide_obstacles(x, y, th, corners, time_step)
        for oc in opponent_corners or ():
            col |= self._pairwise(corners, np.ascontiguousarray(oc.reshape(-1, 4, 2)))
        return off, col

    def unsafe_actions_moves(self, x, y, th, time_step: int, n: int, a: int, m: int, opponents=None):
        """(offroad, collide) shaped (n, a, m) for ego poses (n * a,) and opponents (n, a, m, 4, 2) each."""
        x, y, th = (np.ascontiguousarray(v, dtype=float) for v in (x, y, th))
        corners = self.corners(x, y, th)
        off = self.offroad(corners).reshape(n, a, 1)
        col = self.collide_obstacles(x, y, th, corners, time_step).reshape(n, a, 1)
        off = np.broadcast_to(off, (n, a, m))
        col = np.broadcast_to(col, (n, a, m)).copy()
        if opponents:
            ego = np.broadcast_to(corners.reshape(n, a, 1, 4, 2), (n, a, m, 4, 2)).reshape(-1, 4, 2)
            ego = np.ascontiguousarray(ego)
            for oc in opponents:
                col |= self._pairwise(ego, np.ascontiguousarray(oc.reshape(-1, 4, 2))).reshape(n, a, m)
        return off, col

    def _pairwise(self, ego: np.ndarray, other: np.ndarray) -> np.ndarray:
        if self.mode == "centre-distance":
            return _pairwise_paper(ego, other, self.threshold)
        return _pairwise_sat(ego, other, self.margin)


def rects_collide_by_swept_kernel(corners, polys, counts, margin: float) -> np.ndarray:
    """``geometry.sat.rects_collide`` (rectangles within ``margin`` of a convex obstacle piece) by
    ``geometry.swept.swept_collide`` with nothing grown: the rectangle is its own hull, the same separating-axis
    test and exact distance decide, and the bounding-box prefilter is the same.  (A piece of fewer than 3
    vertices is decided conservatively, as ``swept_collide`` does.)  The arrays have the types of the swept
    areas' calls, so the continuous-time game compiles one collision kernel."""
    from ..geometry.swept import swept_collide

    c = np.array(corners, dtype=np.float64, order="C").reshape(-1, 4, 2)
    n, m = len(c), len(polys)
    grow = np.zeros(m)
    grow.flags.writeable = False  # as the swept table's
    return swept_collide(c, np.full(n, 4, dtype=np.int64), np.zeros(n), polys, counts, grow, float(margin))


# ----------------------------------------------------------------------- kernels
@njit(cache=True)
def _pairwise_sat(a, b, margin):
    n = a.shape[0]
    out = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        out[i] = convex_overlap(a[i], b[i], 4, margin)
    return out


@njit(cache=True)
def _pairwise_paper(a, b, threshold):
    """The paper's check_collision between rectangles given by corners (converted to its integers)."""
    n = a.shape[0]
    out = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        ax, ay, ath, al, aw = _rect_params(a[i])
        bx, by, bth, bl, bw = _rect_params(b[i])
        out[i] = paper_check_collision(_cm(ax), _cm(ay), _cm(ath), _cm(al), _cm(aw),
                                       _cm(bx), _cm(by), _cm(bth), _cm(bl), _cm(bw), threshold * 100.0)
    return out


@njit(cache=True)
def _cm(v):
    """Metres (or radians) to the paper's integers (x 100), rounding to the nearest integer."""
    return np.int64(np.floor(v * 100.0 + 0.5))


@njit(cache=True)
def _rect_params(c):
    cx = 0.25 * (c[0, 0] + c[1, 0] + c[2, 0] + c[3, 0])
    cy = 0.25 * (c[0, 1] + c[1, 1] + c[2, 1] + c[3, 1])
    lx, ly = c[1, 0] - c[0, 0], c[1, 1] - c[0, 1]
    wx, wy = c[3, 0] - c[0, 0], c[3, 1] - c[0, 1]
    return cx, cy, np.arctan2(ly, lx), np.sqrt(lx * lx + ly * ly), np.sqrt(wx * wx + wy * wy)


@njit(cache=True)
def _paper_setup(length, width, rects, threshold):
    """Per obstacle: its two circle centres and its reach; the ego's reach, sizes (cm) and threshold (cm)."""
    lc, wc = _cm(length), _cm(width)
    nr = rects.shape[0]
    obs = np.empty((nr, 2, 2), dtype=np.int64)
    reach_obs = np.empty(nr)
    for r in range(nr):
        obs[r] = paper_circle_centres(rects[r, 0], rects[r, 1], rects[r, 2], rects[r, 3], rects[r, 4])
        reach_obs[r] = 0.5 * (paper_circle_radius(rects[r, 3], rects[r, 4]) / 2.0) + 2.0
    # centres lie within reach_cm of the rectangle centre: farther pairs cannot collide
    reach = 0.5 * (paper_circle_radius(lc, wc) / 2.0) + 2.0
    return obs, reach_obs, reach, lc, wc, threshold * 100.0


@njit(cache=True)
def _paper_collide_one(xi_m, yi_m, thi, lc, wc, rects, obs, reach_obs, reach, thr):
    """The paper's check_collision of one ego pose against every obstacle rectangle."""
    xi, yi = _cm(xi_m), _cm(yi_m)
    ego = np.empty((2, 2), dtype=np.int64)
    done = False
    for r in range(rects.shape[0]):
        far = thr + reach + reach_obs[r]
        if abs(xi - rects[r, 0]) > far or abs(yi - rects[r, 1]) > far:
            continue
        if not done:
            ego = paper_circle_centres(xi, yi, _cm(thi), lc, wc)
            done = True
        for a in range(2):
            for b in range(2):
                dx = float(ego[a, 0] - obs[r, b, 0])
                dy = float(ego[a, 1] - obs[r, b, 1])
                if thr > math.sqrt(dx * dx + dy * dy):
                    return True
    return False


@njit(cache=True)
def _paper_collide_serial(x, y, th, length, width, rects, threshold):
    """Ego poses against obstacle rectangles (R, 5) int64 [cx_cm, cy_cm, theta_crad, length_cm, width_cm].

    Same arithmetic as the paper's check_collision, with each obstacle's circle centres computed once.
    """
    obs, reach_obs, reach, lc, wc, thr = _paper_setup(length, width, rects, threshold)
    out = np.zeros(x.shape[0], dtype=np.bool_)
    for i in range(x.shape[0]):
        out[i] = _paper_collide_one(x[i], y[i], th[i], lc, wc, rects, obs, reach_obs, reach, thr)
    return out


@njit(cache=True, parallel=True)
def _paper_collide_parallel(x, y, th, length, width, rects, threshold):
    """``_paper_collide_serial`` over the poses in parallel."""
    obs, reach_obs, reach, lc, wc, thr = _paper_setup(length, width, rects, threshold)
    out = np.zeros(x.shape[0], dtype=np.bool_)
    for i in prange(x.shape[0]):
        out[i] = _paper_collide_one(x[i], y[i], th[i], lc, wc, rects, obs, reach_obs, reach, thr)
    return out


#: below this many poses the threads cost more than they save (measured: 25-140 ms per small call under load)
PAPER_PARALLEL_MIN = 4096


def _paper_collide(x, y, th, length, width, rects, threshold):
    kernel = _paper_collide_parallel if len(x) >= PAPER_PARALLEL_MIN else _paper_collide_serial
    return kernel(x, y, th, length, width, rects, threshold)


def _paper_obstacle_rects(task: PlanningTask, steps: list[int]) -> dict[int, np.ndarray]:
    """Per time step, obstacles as the paper's ST_RECTANGLE integers [cx, cy, theta, length, width] x 100
    (the minimum rotated rectangle for non-rectangular shapes)."""
    import shapely

    def rect_of(shape) -> list[float]:
        if isinstance(shape, Rectangle):
            return [shape.center[0], shape.center[1], shape.orientation, shape.length, shape.width]
        mrr = shapely.minimum_rotated_rectangle(shape.to_shapely())
        c = np.array(mrr.exterior.coords)[:4]
        e1, e2 = c[1] - c[0], c[2] - c[1]
        l1, l2 = np.hypot(*e1), np.hypot(*e2)
        th = np.arctan2(e1[1], e1[0]) if l1 >= l2 else np.arctan2(e2[1], e2[0])
        ctr = c.mean(axis=0)
        return [ctr[0], ctr[1], th, max(l1, l2), min(l1, l2)]

    static = [rect_of(o.shape) for o in task.static_obstacles]
    out = {}
    for ts in steps:
        rows = list(static)
        for o in task.dynamic_obstacles:
            occ = o.occupancy_at(ts)
            if occ is not None:
                rows.append(rect_of(occ))
        out[ts] = np.trunc(np.array(rows, dtype=float).reshape(-1, 5) * 100.0).astype(np.int64)  # d2i
    return out
