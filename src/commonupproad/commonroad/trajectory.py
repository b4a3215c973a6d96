"""Turn a game plan into a dense, dt-resolution ego trajectory."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..dynamics.unicycle import unicycle_samples
from ..engine.search import Plan
from ..game.model import DFSModel


@dataclass(frozen=True, eq=False)
class EgoTrajectory:
    """Ego states at every scenario time step, initial state first."""

    time_steps: np.ndarray  # (T,) int
    states: np.ndarray  # (T, 4): x, y, theta, v
    accelerations: np.ndarray  # (T,) input held during the step that starts here
    yaw_rates: np.ndarray  # (T,)
    steering_angles: np.ndarray  # (T,) KS steering angle that realises the yaw rate
    goal_time_step: int | None = None

    def __len__(self) -> int:
        return len(self.time_steps)

    def to_dict(self) -> dict:
        return {
            "time_step": self.time_steps.tolist(),
            "x": self.states[:, 0].round(4).tolist(),
            "y": self.states[:, 1].round(4).tolist(),
            "orientation": self.states[:, 2].round(5).tolist(),
            "velocity": self.states[:, 3].round(4).tolist(),
            "steering_angle": self.steering_angles.round(5).tolist(),
        }


def plan_to_trajectory(model: DFSModel, plan: Plan) -> EgoTrajectory:
    """Sample the plan at every dt: exact flow inside a period, rounded state at its end."""
    k = model.config.period_steps
    dt = model.task.dt
    real = model.real(plan.qstates)
    rows = [real[0]]
    acc, yaw = [], []
    for t, a_idx in enumerate(plan.actions):
        a, w = float(model.acc[a_idx]), float(model.yaw[a_idx])
        sub = unicycle_samples(real[t], a, w, dt, k)
        sub[-1] = real[t + 1]
        rows.extend(sub)
        acc.extend([a] * k)
        yaw.extend([w] * k)
    states = np.array(rows)
    acc.append(acc[-1] if acc else 0.0)
    yaw.append(yaw[-1] if yaw else 0.0)
    acc_a, yaw_a = np.array(acc), np.array(yaw)
    wheelbase = model.task.ego.vehicle.wheelbase
    with np.errstate(divide="ignore", invalid="ignore"):
        steer = np.where(states[:, 3] > 1e-6, np.arctan(yaw_a * wheelbase / np.maximum(states[:, 3], 1e-6)), 0.0)
    t0 = model.time_step(0)
    steps = np.arange(t0, t0 + len(states))
    hits = model.task.goal.reached_many(steps, states[:, 0], states[:, 1], states[:, 2], states[:, 3])
    goal_ts = int(steps[np.argmax(hits)]) if hits.any() else None
    return EgoTrajectory(steps, states, acc_a, yaw_a, steer, goal_ts)


def heading_wrap(theta: float) -> float:
    return math.atan2(math.sin(theta), math.cos(theta))


def run_to_trajectory(game, run) -> EgoTrajectory:
    """Sample a synthesised run at every dt: the game's own sub-steps, rounded states at period ends."""
    dyn = game.dynamics
    rows = [dyn.pose(game.ego_real(run.qstates[0][None, :]))]
    deltas = []
    is_ks = dyn.kind == "ks"
    if is_ks:
        deltas.append(game.ego_real(run.qstates[0][None, :])[:, 2])
    for t, (a, m) in enumerate(zip(run.actions, run.moves)):
        tr = game.successors(run.qstates[t][None, :], t, keep_sub=True)
        sub = np.asarray(tr.sub[0, a, m])  # (k, D_ego)
        rows.append(dyn.pose(sub))
        if is_ks:
            deltas.append(sub[:, 2])
    x = np.concatenate([np.ravel(r[0]) for r in rows])
    y = np.concatenate([np.ravel(r[1]) for r in rows])
    th = np.concatenate([np.ravel(r[2]) for r in rows])
    v = np.concatenate([np.ravel(r[3]) for r in rows])
    states = np.column_stack([x, y, th, v])
    dt = game.task.dt
    acc = np.append(np.diff(v) / dt, 0.0)
    yaw = np.append(np.diff(np.unwrap(th)) / dt, 0.0)
    if len(states) > 1:
        acc[-1], yaw[-1] = acc[-2], yaw[-2]
    wheelbase = game.task.ego.vehicle.wheelbase
    if is_ks:
        steer = np.concatenate([np.ravel(d) for d in deltas])
    else:
        steer = np.where(v > 1e-6, np.arctan(yaw * wheelbase / np.maximum(v, 1e-6)), 0.0)
    steps = np.arange(game.t0, game.t0 + len(states))
    hits = game.task.goal.reached_many(steps, x, y, th, v)
    goal_ts = int(steps[np.argmax(hits)]) if hits.any() else None
    return EgoTrajectory(steps, states, acc, yaw, steer, goal_ts)
