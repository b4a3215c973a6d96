"""The depth-first engine's view of the game: one state at a time, unicycle dynamics, shapely predicates.

One step from state ``s`` at game time ``t``:
  1. the controller picks an action (acceleration, yaw rate) allowed by the guards;
  2. (opponents follow their known predictions in this model);
  3. the unicycle ODE is integrated exactly over the period and the result is
     rounded to the fixed-point grid.
offroad, collide and goal are evaluated at every scenario time step (dt) inside
each period; game time ``t`` is scenario time step ``t0 + t * period_steps``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely

from ..dynamics.unicycle import unicycle_substep_successors
from ..geometry.checks import SafetyChecker
from ..scenario.task import PlanningTask, VehicleState
from .config import DEFAULT_HORIZON, MAX_AUTO_HORIZON, GameConfig
from .fixed_point import dequantize, quantize


@dataclass(frozen=True)
class Expansion:
    """The successors of one state, one row per action."""

    states: np.ndarray  # (A, 4) int64 fixed-point
    allowed: np.ndarray  # guard holds
    offroad: np.ndarray
    collide: np.ndarray
    goal: np.ndarray  # the goal holds at some time step of the period

    @property
    def safe(self) -> np.ndarray:
        return self.allowed & ~self.offroad & ~self.collide


class DFSModel:
    """Orchestrates dynamics, geometry and goal for search engines."""

    def __init__(self, task: PlanningTask, config: GameConfig | None = None):
        self.task = task
        self.config = (config or GameConfig()).validate()
        self.actions = self.config.actions
        self.acc = np.array([a.acceleration for a in self.actions])
        self.yaw = np.array([a.yaw_rate for a in self.actions])
        self.period = task.dt * self.config.period_steps
        self.resolution = self.config.resolution
        veh = task.ego.vehicle
        self.v_max = self.config.v_max if self.config.v_max is not None else veh.v_max
        #: |yaw rate| <= v * tan(delta_max) / wheelbase keeps the plan steerable by a KS vehicle
        self.yaw_per_speed = math.tan(min(abs(veh.steering_min), abs(veh.steering_max))) / veh.wheelbase
        self.checker = SafetyChecker(task, margin=self.config.safety_margin)
        self.t0 = task.ego.initial_state.time_step
        goal_area = task.goal.position_area
        if goal_area is not None:
            shapely.prepare(goal_area)
        self._goal_area = goal_area

    # ------------------------------------------------------------------ states
    @property
    def horizon(self) -> int:
        """Number of periods: the configured one, or one that covers the goal's first time step."""
        if self.config.horizon is not None:
            return self.config.horizon
        start = self.task.goal.time_interval.start - self.t0
        needed = math.ceil(max(start, 0) / self.config.period_steps)
        return int(min(MAX_AUTO_HORIZON, max(DEFAULT_HORIZON, needed)))

    def time_step(self, t: int) -> int:
        """Scenario time step of game time ``t``."""
        return self.t0 + t * self.config.period_steps

    def initial_state(self) -> np.ndarray:
        s = self.task.ego.initial_state
        real = np.array([[s.position[0], s.position[1], s.orientation, s.velocity]])
        return quantize(real, self.resolution)[0]

    def real(self, qstates: np.ndarray) -> np.ndarray:
        return dequantize(np.atleast_2d(qstates).astype(np.int64), self.resolution)

    def vehicle_state(self, qstate: np.ndarray, t: int) -> VehicleState:
        x, y, th, v = self.real(qstate)[0]
        return VehicleState(self.time_step(t), (float(x), float(y)), float(th), float(v))

    # -------------------------------------------------------------- predicates
    def check(self, qstates: np.ndarray, t: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(offroad, collide, goal) for fixed-point states at game time ``t``."""
        real = self.real(qstates)
        ts = self.time_step(t)
        offroad, collide = self.checker.unsafe(real, ts)
        goal = self.task.goal.reached_many(ts, real[:, 0], real[:, 1], real[:, 2], real[:, 3])
        return offroad, collide, goal

    def expand(self, qstate: np.ndarray, t: int) -> Expansion:
        """Successors of ``qstate`` at game time ``t`` (they live at ``t + 1``).

        Safety is checked at every scenario time step inside the period (on the
        exact flow) and at the period's end (on the rounded successor).
        """
        k = self.config.period_steps
        real = self.real(qstate)[0]
        sub = unicycle_substep_successors(real, self.acc, self.yaw, self.task.dt, k)
        v0, v1 = real[3], sub[:, -1, 3]
        allowed = (v1 >= 0.0) & (v1 <= self.v_max)
        allowed &= np.abs(self.yaw) <= np.minimum(v0, v1) * self.yaw_per_speed + 1e-12
        q = quantize(sub[:, -1, :], self.resolution)
        sub[:, -1, :] = self.real(q)  # the period's end is checked on the rounded state
        na = len(q)
        base = self.time_step(t)
        rects = self.checker.rectangles(sub.reshape(na * k, 4)).reshape(na, k)
        offroad = self.checker.offroad(rects.ravel()).reshape(na, k).any(axis=1)
        collide = np.zeros(na, dtype=bool)
        goal = np.zeros(na, dtype=bool)
        reached = self.task.goal.reached_many
        for j in range(k):
            collide |= self.checker.collide(rects[:, j], base + j + 1)
            if self._goal_open(base + j + 1):
                s = sub[:, j, :]
                goal |= reached(base + j + 1, s[:, 0], s[:, 1], s[:, 2], s[:, 3])
        return Expansion(q, allowed, offroad, collide, goal & allowed)

    def _goal_open(self, time_step: int) -> bool:
        return any(g.time_step.start <= time_step <= g.time_step.end for g in self.task.goal.states)

    def goal_distance(self, qstates: np.ndarray) -> np.ndarray:
        """A heuristic distance to the goal (m), for ordering the search."""
        real = self.real(qstates)
        d = np.zeros(len(real))
        if self._goal_area is not None:
            d += shapely.distance(shapely.points(real[:, :2]), self._goal_area)
        for g in self.task.goal.states[:1]:
            if g.orientation is not None:
                mid = 0.5 * (g.orientation.start + g.orientation.end)
                d += 5.0 * np.abs(np.arctan2(np.sin(real[:, 2] - mid), np.cos(real[:, 2] - mid)))
            if g.velocity is not None:
                d += np.maximum(g.velocity.start - real[:, 3], 0) + np.maximum(real[:, 3] - g.velocity.end, 0)
        return d

    def goal_possible_in_period(self, t: int) -> bool:
        """Whether the goal's time interval reaches into the period that starts at game time ``t``."""
        return self.time_step(t) + 1 <= self.task.goal.time_interval.end

    def goal_within_horizon(self) -> bool:
        ti = self.task.goal.time_interval
        return ti.start <= self.time_step(self.horizon) and ti.end >= self.t0
