"""The timed game of one PlanningTask, batched over many states at once.

One step from a layer of fixed-point states at game time ``t``:
  1. the controller picks an action allowed by its guards (controllable);
  2. every nondeterministic opponent picks a longitudinal move (uncontrollable);
  3. the ego ODE is integrated over the period with the inputs held, and the
     state is rounded to the fixed-point grid.
offroad, collide and goal are evaluated at every scenario time step inside
the period; with ``options.time == "continuous"`` offroad and collide are
evaluated on the ego's swept area over every interval between consecutive
time steps instead (against the obstacles' swept occupancies and the road).
A transition is *unsafe* if offroad or collide holds at any of them; unsafe
successors are terminal (a crash ends the run).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..scenario.task import PlanningTask, VehicleState
from .dynamics import Dynamics, make_dynamics
from .opponents import Opponents
from .options import GameOptions, preset
from .predicates import Predicates

#: without an explicit horizon: cover the goal's first time step, within these bounds (periods);
#: exhaustive synthesis grows geometrically with the horizon, so the cap is small
MIN_AUTO_HORIZON = 4
MAX_AUTO_HORIZON = 6


@dataclass(frozen=True, eq=False)
class Transitions:
    """Successors of N states: one row per (state, action, opponent move)."""

    nxt: np.ndarray  # (N, A, M, D) int64
    allowed: np.ndarray  # (N, A) controller guards
    offroad: np.ndarray  # (N, A, M) at some time step of the period
    collide: np.ndarray  # (N, A, M)
    goal: np.ndarray  # (N, A, M) the goal holds at some time step of the period
    goal_safe: np.ndarray  # (N, A, M) the goal holds at a time step with no unsafe one before it
    sub: Optional[np.ndarray] = None  # (N, A, M, k, D_ego) real ego states, when requested
    #: (N, A, M) int: the first sub-step (0..k-1) of the period that is unsafe, k if none (when requested)
    first_unsafe: Optional[np.ndarray] = None
    #: (N, A, M) bool: the ego is off the road at that sub-step (when requested)
    first_offroad: Optional[np.ndarray] = None

    @property
    def unsafe(self) -> np.ndarray:
        return self.offroad | self.collide


class TimedGame:
    """A PlanningTask plus GameOptions: the game the engines solve."""

    def __init__(self, task: PlanningTask, options: GameOptions, initial: Optional[VehicleState] = None):
        self.task = task
        self.options = options.validate()
        self.dynamics: Dynamics = make_dynamics(task, self.options)
        self.opponents = Opponents(task, self.options)
        self.initial_vehicle_state = initial or task.ego.initial_state
        q0 = self.dynamics.to_fixed(self.dynamics.initial_real(self.initial_vehicle_state)[None, :])
        self.dynamics.heading0 = float(self.dynamics.pose(self.dynamics.to_real(q0))[2][0])
        if self.dynamics.kind == "paper":
            self.dynamics.heading0_int = int(q0[0, 2])
        self.t0 = self.initial_vehicle_state.time_step
        self.k = self.options.period_steps
        self.period = task.dt * self.k
        from ..resources import check_time_steps

        # obstacle tables hold a few polygons of every obstacle at every time step
        per_step = 512 + 1024 * (len(task.dynamic_obstacles) + len(task.static_obstacles))
        check_time_steps(self.horizon, self.k, per_step)
        steps = range(self.t0, self.t0 + self.horizon * self.k + 1)
        self.predicates = Predicates(task, self.options, steps, exclude_ids=self.opponents.ids)
        self._goal_distance = None  # geometry.distance.AreaDistance of the goal region, built on first use

    @classmethod
    def from_task(cls, task: PlanningTask, preset_name: str = "default", initial: Optional[VehicleState] = None,
                  **options) -> "TimedGame":
        return cls(task, preset(preset_name, **options), initial)

    # ------------------------------------------------------------------ layout
    @property
    def horizon(self) -> int:
        if self.options.horizon is not None:
            return self.options.horizon
        start = self.task.goal.time_interval.start - self.t0
        return int(min(MAX_AUTO_HORIZON, max(MIN_AUTO_HORIZON, math.ceil(max(start, 0) / self.k))))

    @property
    def n_actions(self) -> int:
        return self.dynamics.n_actions

    @property
    def n_moves(self) -> int:
        return self.opponents.n_moves

    @property
    def action_names(self) -> tuple[str, ...]:
        return self.options.names

    @property
    def state_labels(self) -> tuple[str, ...]:
        opp = tuple(f"opp{p.obstacle_id}_{x}" for p in self.opponents.paths for x in ("s_cm", "v_cms"))
        return tuple(self.dynamics.labels) + opp

    @property
    def dim(self) -> int:
        return len(self.state_labels)

    def time_step(self, t: int) -> int:
        return self.t0 + t * self.k

    def initial_state(self) -> np.ndarray:
        ego = self.dynamics.to_fixed(self.dynamics.initial_real(self.initial_vehicle_state)[None, :])[0]
        return np.concatenate([ego, self.opponents.initial_state()]).astype(np.int64)

    def ego_real(self, q: np.ndarray) -> np.ndarray:
        d = self.dynamics.dim
        return self.dynamics.to_real(np.asarray(q)[..., :d])

    def vehicle_state(self, q: np.ndarray, t: int) -> VehicleState:
        x, y, th, v = (float(a) for a in self.dynamics.pose(self.ego_real(np.asarray(q)[None, :]))[0:4])
        return VehicleState(self.time_step(t), (x, y), th, v)

    # ------------------------------------------------------------- predicates
    def check_states(self, q: np.ndarray, t: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(offroad, collide, goal) of fixed-point states (N, D) at game time ``t``."""
        q = np.atleast_2d(q)
        x, y, th, v = self.dynamics.pose(self.ego_real(q))
        ts = self.time_step(t)
        opp = self._opponent_corners_now(q)
        off, col = self.predicates.unsafe(x, y, th, ts, opp)
        goal = self.task.goal.reached_many(ts, x, y, th, v)
        return off, col, goal

    def _opponent_corners_now(self, q: np.ndarray):
        if not self.opponents.count:
            return None
        d = self.dynamics.dim
        s = q[:, d::2].astype(float) / 100.0  # (N, n_opp)
        return [self.opponents.corners(s[:, o], o) for o in range(self.opponents.count)]

    def successors(self, q: np.ndarray, t: int, keep_sub: bool = False, first_unsafe: bool = False) -> Transitions:
        """All successors of the layer ``q`` (N, D) at game time ``t`` (``first_unsafe``: also where in the period
        each transition first becomes unsafe)."""
        q = np.ascontiguousarray(np.atleast_2d(q), dtype=np.int64)
        n, d_ego = len(q), self.dynamics.dim
        a, m, k = self.n_actions, self.n_moves, self.k
        sub, nxt_ego, allowed = self.dynamics.step(q[:, :d_ego])  # (N, A, k, De), (N, A, De)
        x, y, th, v = self.dynamics.pose(sub)  # (N, A, k)
        base = self.time_step(t)
        if self.opponents.count:
            osub, onxt = self.opponents.advance(q[:, d_ego:], self.task.dt, k)  # (N, M, k, n, 2), (N, M, 2n)
        offroad = np.zeros((n, a, m), dtype=bool)
        collide = np.zeros((n, a, m), dtype=bool)
        goal = np.zeros((n, a, m), dtype=bool)
        goal_safe = np.zeros((n, a, m), dtype=bool)
        unsafe_so_far = np.zeros((n, a, m), dtype=bool)
        first = np.full((n, a, m), k, dtype=np.int64) if first_unsafe else None
        first_off = np.zeros((n, a, m), dtype=bool) if first_unsafe else None

        def mark(j, off_j, col_j):
            new = (off_j | col_j) & (first == k)
            first[new] = j
            first_off[new] = off_j[new]

        reached = self.task.goal.reached_many
        goal_open = self._goal_open
        continuous = self.options.time == "continuous"
        if continuous:
            start = self.ego_real(q)  # (N, De): the rounded state the period starts from
            bounds = self.dynamics.chord_bounds(start, sub)  # (N, A, k)
            x0, y0, th0, _ = self.dynamics.pose(start)
            prev = np.repeat(self.predicates.corners(x0, y0, th0), a, axis=0)  # (N * A, 4, 2)
        for j in range(k):
            ts = base + j + 1
            xj, yj, tj, vj = x[:, :, j].ravel(), y[:, :, j].ravel(), th[:, :, j].ravel(), v[:, :, j].ravel()
            if continuous:
                # the swept area over [ts - 1, ts]: it contains the rectangles at both ends
                cur = self.predicates.corners(xj, yj, tj)
                off_j, col_j = self.predicates.swept_unsafe(prev, cur, bounds[:, :, j].ravel(), ts - 1)
                prev = cur
                off_j = np.broadcast_to(off_j.reshape(n, a, 1), (n, a, m))
                col_j = np.broadcast_to(col_j.reshape(n, a, 1), (n, a, m))
                if first_unsafe:
                    mark(j, off_j, col_j)
                offroad |= off_j
                collide |= col_j
                unsafe_so_far |= off_j | col_j
                if goal_open(ts):
                    g = reached(ts, xj, yj, tj, vj).reshape(n, a, 1)
                    goal |= g
                    goal_safe |= g & ~unsafe_so_far
                continue
            opp = None
            if self.opponents.count:
                # opponent rectangles for every (state, move), repeated over actions
                opp = [np.repeat(self.opponents.corners(osub[:, :, j, o, 0], o)[:, None], a, axis=1)
                       for o in range(self.opponents.count)]  # each (N, A, M, 4, 2)
            off_j, col_j = self.predicates.unsafe_actions_moves(xj, yj, tj, ts, n, a, m, opp)
            if first_unsafe:
                mark(j, off_j, col_j)
            offroad |= off_j
            collide |= col_j
            unsafe_so_far |= off_j | col_j
            if goal_open(ts):
                g = reached(ts, xj, yj, tj, vj).reshape(n, a, 1)
                goal |= g
                goal_safe |= g & ~unsafe_so_far
        nxt = np.empty((n, a, m, self.dim), dtype=np.int64)
        nxt[..., :d_ego] = nxt_ego[:, :, None, :]
        if self.opponents.count:
            nxt[..., d_ego:] = onxt[:, None, :, :]
        return Transitions(nxt, allowed, offroad, collide, goal, goal_safe,
                           np.broadcast_to(sub[:, :, None], (n, a, m) + sub.shape[2:]) if keep_sub else None,
                           first, first_off)

    def successor_states(self, q: np.ndarray, t: int) -> tuple[np.ndarray, np.ndarray]:
        """Fixed-point successors (N, A, M, D) and guards (N, A) without predicates (periods of one step)."""
        q = np.ascontiguousarray(np.atleast_2d(q), dtype=np.int64)
        n, d_ego = len(q), self.dynamics.dim
        a, m = self.n_actions, self.n_moves
        if hasattr(self.dynamics, "step_end"):
            nxt_ego, allowed = self.dynamics.step_end(q[:, :d_ego])
        else:
            _, nxt_ego, allowed = self.dynamics.step(q[:, :d_ego])
        if not self.opponents.count:
            return nxt_ego.reshape(n, a, 1, d_ego), allowed
        nxt = np.empty((n, a, m, self.dim), dtype=np.int64)
        nxt[..., :d_ego] = nxt_ego[:, :, None, :]
        _, onxt = self.opponents.advance(q[:, d_ego:], self.task.dt, self.k)
        nxt[..., d_ego:] = onxt[:, None, :, :]
        return nxt, allowed

    def _goal_open(self, time_step: int) -> bool:
        return any(g.time_step.start <= time_step <= g.time_step.end for g in self.task.goal.states)

    # ------------------------------------------------------------------- costs
    def distance_to_goal(self, q: np.ndarray) -> np.ndarray:
        """Distance (m) from the ego position of states (..., D) to the goal region (0 inside)."""
        if self._goal_distance is None:
            from ..geometry.distance import AreaDistance

            self._goal_distance = AreaDistance(self.task.goal.position_area)
        x, y, _, _ = self.dynamics.pose(self.ego_real(q))
        return self._goal_distance(x, y)
