"""The thin DFS planner: verdicts, independent re-checks of plans, limits and interrupts."""
import numpy as np
import pytest
import shapely

from blocked_road import write_blocked_road
from commonupproad.commonroad.trajectory import plan_to_trajectory
from commonupproad.engine.search import (
    GOAL_REACHED, INCONCLUSIVE, NO_SAFE_PLAN, SAFE_GOAL_UNKNOWN, SAFE_NO_GOAL, SearchLimits, plan_safe,
)
from commonupproad.game import GameConfig, DFSModel
from commonupproad.scenario import VehicleState, load_task
from commonupproad.scenario.demos import DEMOS
from commonupproad.scenario.shapes import Rectangle


def independent_check(task, traj):
    """Re-check every dt state with plain shapely: on the road, no overlap with any obstacle."""
    road = task.road.drivable_area
    veh = task.ego.vehicle
    for ts, s in zip(traj.time_steps, traj.states):
        rect = Rectangle(veh.length, veh.width, (s[0], s[1]), s[2]).shapely
        assert road.covers(rect), f"off the road at time step {ts}"
        for o in task.static_obstacles:
            assert not rect.intersects(o.shape.to_shapely()), f"hits static obstacle {o.id} at {ts}"
        for o in task.dynamic_obstacles:
            occ = o.occupancy_at(int(ts))
            assert occ is None or not rect.intersects(occ.to_shapely()), f"hits obstacle {o.id} at {ts}"


@pytest.mark.parametrize("name", sorted(DEMOS))
def test_demo_plans_are_safe_and_reach_the_goal(demo_dir, name):
    task = load_task(demo_dir[name])
    model = DFSModel(task, GameConfig(**DEMOS[name].dfs))
    result = plan_safe(model, SearchLimits(max_states=200_000, time_limit=120))
    assert result.verdict == GOAL_REACHED
    plan = result.plan
    assert len(plan.actions) == model.horizon
    traj = plan_to_trajectory(model, plan)
    # dt resolution: one state per scenario time step
    assert np.array_equal(np.diff(traj.time_steps), np.ones(len(traj) - 1))
    assert len(traj) == model.horizon * model.config.period_steps + 1
    independent_check(task, traj)
    i = int(traj.goal_time_step - traj.time_steps[0])
    s = traj.states[i]
    assert task.goal.reached(VehicleState(int(traj.time_steps[i]), (s[0], s[1]), s[2], s[3]))


def test_unavoidable_collision_is_no_safe_plan(tmp_path):
    task = load_task(write_blocked_road(tmp_path, speed=20.0))
    result = plan_safe(DFSModel(task, GameConfig(horizon=6)))
    assert result.verdict == NO_SAFE_PLAN and result.plan is None
    assert result.stats.stopped_by is None


def test_safe_but_goal_blocked_is_exhaustive(tmp_path):
    task = load_task(write_blocked_road(tmp_path, speed=4.0))
    model = DFSModel(task, GameConfig(horizon=5))
    result = plan_safe(model)
    assert result.verdict == SAFE_NO_GOAL
    assert result.plan is not None and result.plan.goal_step is None
    independent_check(task, plan_to_trajectory(model, result.plan))


def test_initial_state_in_collision(tmp_path):
    task = load_task(write_blocked_road(tmp_path, speed=5.0, block_x=6.0))
    result = plan_safe(DFSModel(task, GameConfig(horizon=3)))
    assert result.verdict == NO_SAFE_PLAN
    assert "initial state" in result.notes[0]


def test_state_budget_stops_honestly(demo_dir):
    task = load_task(demo_dir["tjunction"])
    model = DFSModel(task, GameConfig(**DEMOS["tjunction"].dfs))
    result = plan_safe(model, SearchLimits(max_states=20))
    assert result.stats.stopped_by == "state budget"
    assert result.verdict in (INCONCLUSIVE, SAFE_GOAL_UNKNOWN)
    if result.plan is not None:
        independent_check(task, plan_to_trajectory(model, result.plan))


def test_interrupt_gives_inconclusive(demo_dir, monkeypatch):
    task = load_task(demo_dir["tjunction"])
    model = DFSModel(task, GameConfig(**DEMOS["tjunction"].dfs))
    calls = {"n": 0}
    original = model.expand

    def expand(q, t):
        calls["n"] += 1
        if calls["n"] > 5:
            raise KeyboardInterrupt
        return original(q, t)

    monkeypatch.setattr(model, "expand", expand)
    result = plan_safe(model)
    assert result.verdict == INCONCLUSIVE
    assert result.stats.stopped_by == "interrupt"
    assert result.stats.states_expanded >= 5


def test_guards_keep_speed_non_negative_and_steerable(tmp_path):
    task = load_task(write_blocked_road(tmp_path, speed=0.5))
    model = DFSModel(task, GameConfig(horizon=2))
    exp = model.expand(model.initial_state(), 0)
    real = model.real(exp.states)
    assert np.all(real[exp.allowed, 3] >= 0)
    # at 0.5 m/s braking by 3 m/s^2 for 0.5 s would reverse: not allowed
    assert not exp.allowed[(model.acc < 0)].any()
    # yaw rate 0.3 rad/s needs v >= 0.3 * wheelbase / tan(delta_max) ~ 0.43 m/s: allowed at 0.5 when not slowing
    ok = exp.allowed[(model.acc == 0) & (np.abs(model.yaw) > 0)]
    assert ok.all()
