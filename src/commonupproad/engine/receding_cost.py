"""The route-guided cost of the receding-horizon planner's stage DP (see docs/receding_horizon.md)."""
from __future__ import annotations

from typing import TYPE_CHECKING, Optional

import numpy as np

from ..scenario.route import Route
from ..scenario.task import PlanningTask, _angle_interval_contains

if TYPE_CHECKING:
    from .receding import RecedingOptions


class GoalCost:
    """Route-guided cost of ego states at a time step: remaining distance, schedule, lateral, goal attributes.

    ``d`` is the remaining distance along the route to the goal's stretch of it (Euclidean to the goal area
    when the route misses it; 0 without a goal position).  With ``d0`` the remaining distance at the stage
    start ``ts0`` and the goal's time steps ``[t_s, t_e]``, arriving on a linear schedule between "exactly
    at t_s" and "exactly at t_e" is free; ahead of the first (too early) or behind the second (too late)
    is charged.  Velocity and orientation intervals of the goal are charged near the goal.
    """

    def __init__(self, task: PlanningTask, route: Optional[Route], opts: "RecedingOptions"):
        self.task, self.route, self.o = task, route, opts
        self.area = task.goal.position_area
        self.use_route = route is not None and route.goal_s is not None and self.area is not None
        ti = task.goal.time_interval
        self.t_s, self.t_e = float(ti.start), float(ti.end)
        # where the goal admits (almost) standing still, aim to arrive early_margin steps before it opens
        # and wait inside rather than arrive exactly on time
        can_wait = all(g.velocity is None or g.velocity.start <= 1.0 for g in task.goal.states)
        if can_wait and self.area is not None and opts.early_margin > 0:
            self.t_s = max(float(ti.start) - opts.early_margin, 0.0)
        self.t_arr = self.t_s + opts.arrive_fraction * (float(ti.end) - self.t_s)
        self.d0, self.x0, self.ts0 = 0.0, 0.0, 0

    def distances(self, x, y) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(distance to the goal stretch's entry, lateral offset, distance to its exit) of positions."""
        return self._locate(x, y)[:3]

    def _locate(self, x, y):
        """:meth:`distances` and the route's arc length of the positions (None without route guidance)."""
        import shapely

        x, y = np.asarray(x, float), np.asarray(y, float)
        if self.area is None:
            z = np.zeros(x.shape)
            return z, z, z, None
        if self.use_route:
            s, lat = self.route.locate(x, y)
            return self.route.remaining(s), lat, self.route.remaining_exit(s, self.o.early_depth), s
        d = shapely.distance(shapely.points(np.stack([x.ravel(), y.ravel()], axis=1)), self.area).reshape(x.shape)
        return d, np.zeros(x.shape), d, None

    def distance(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        d, lat, _ = self.distances(x, y)
        return d, lat

    def reset(self, x: float, y: float, time_step: int) -> None:
        d, _, e = self.distances(np.array([x]), np.array([y]))
        self.d0, self.x0 = float(d[0]), float(e[0])
        self.ts0 = int(time_step)

    def __call__(self, x, y, th, v, time_step: int) -> np.ndarray:
        o = self.o
        d, lat, e, s = self._locate(x, y)
        cost = o.progress_weight * d + o.lateral_weight * lat
        if o.speed_weight > 0 and s is not None:
            cost = cost + o.speed_weight * np.maximum(np.asarray(v, float) - self.route.advisory_speed(
                s, lateral=o.curve_lateral), 0.0)
        T = float(time_step)
        if self.t_s > T and self.t_s > self.ts0:  # early: ahead of the schedule that leaves the stretch at t_s
            early = self.x0 * (self.t_s - T) / (self.t_s - self.ts0)
            cost += o.early_weight * np.maximum(early - e, 0.0)
        if self.t_arr > self.ts0:  # late: behind the schedule that enters the stretch at t_arr
            late = self.d0 * max(self.t_arr - T, 0.0) / (self.t_arr - self.ts0)
            cost += o.late_weight * np.maximum(d - late, 0.0)
        else:
            cost += o.late_weight * d
        near = np.clip(1.0 - d / 30.0, 0.0, 1.0)
        extra = np.full(np.shape(d), np.inf)
        for g in self.task.goal.states:
            e = np.zeros(np.shape(d))
            if g.velocity is not None:
                e += o.velocity_weight * (np.maximum(g.velocity.start - v, 0.0) + np.maximum(v - g.velocity.end, 0.0))
            if g.orientation is not None:
                inside = _angle_interval_contains(g.orientation, np.asarray(th, float))
                mid = 0.5 * (g.orientation.start + g.orientation.end)
                off = np.abs(np.arctan2(np.sin(th - mid), np.cos(th - mid)))
                e += o.orientation_weight * np.where(inside, 0.0, off)
            extra = np.minimum(extra, e)
        return cost + near * extra
