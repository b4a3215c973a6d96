"""Exhaustive synthesis on real games: brute force on small instances, independent re-checks of plans."""
import numpy as np
import pytest

from commonupproad.commonroad.files import make_solution
from commonupproad.commonroad.trajectory import run_to_trajectory
from commonupproad.engine.dp import optimize
from commonupproad.engine.explore import Limits, explore
from commonupproad.engine.fixpoint import NOT_SATISFIED, OBJECTIVES, SATISFIED, solve
from commonupproad.engine.single_horizon import GOAL_REACHED, NO_SAFE_PLAN, PLAN_INCONCLUSIVE, synthesize
from commonupproad.game.timed_game import TimedGame
from commonupproad.scenario import load_task, read_scenario
from commonupproad.scenario.demos import DEMOS
from blocked_road import write_blocked_road
from independent import independent_check
from toy_game import brute_reachable, brute_win, brute_winning_actions


def assert_matches_brute_force(game):
    graph = explore(game)
    ref = brute_reachable(game)
    for t, layer in enumerate(graph.layers):
        assert {row.tobytes() for row in layer} == set(ref[t])
    for objective, mode in OBJECTIVES.items():
        res = solve(graph, objective)
        for t in range(game.horizon):
            for i, q in enumerate(graph.layers[t]):
                assert res.win[t][i] == brute_win(game, q, t, mode)
                assert list(np.flatnonzero(res.strategy.allowed[t][i])) == brute_winning_actions(game, q, t, mode)


@pytest.mark.parametrize("opponents", ["replay", "nondeterministic"])
def test_real_game_matches_brute_force(demo_dir, opponents):
    task = load_task(demo_dir["tjunction"])
    game = TimedGame.from_task(task, "unicycle", horizon=2, period_steps=8, opponents=opponents, max_opponents=1,
                               inputs=((0.0, -1.0), (0.0, 0.0), (1.0, 1.0)))
    assert_matches_brute_force(game)


@pytest.mark.parametrize("opponents", ["replay", "nondeterministic"])
def test_one_step_periods_deduplicate_before_predicates(demo_dir, opponents):
    """The paper preset (period = dt) takes the deduplicate-first path; it must equal brute force."""
    task = load_task(demo_dir["overtake"])
    game = TimedGame.from_task(task, "paper", horizon=3, opponents=opponents, max_opponents=1)
    assert game.k == 1
    assert_matches_brute_force(game)


@pytest.mark.parametrize("name", sorted(DEMOS))
def test_demo_synthesis_plan_is_safe(demo_synthesis, name):
    task, game, plan = demo_synthesis(name)
    assert plan.verdict == GOAL_REACHED and plan.safe == SATISFIED and plan.goal_guaranteed == SATISFIED
    traj = run_to_trajectory(game, plan.run)
    assert np.array_equal(np.diff(traj.time_steps), np.ones(len(traj) - 1))
    independent_check(task, traj)
    assert traj.goal_time_step is not None
    # the run follows the permissive safe strategy
    for t, (q, a) in enumerate(zip(plan.run.qstates, plan.run.actions)):
        assert a in plan.strategy.allowed_actions(q, t)
    # and the DP value is the optimum over the strategy: no permitted first action has a better Q-value
    q0 = plan.optimal.qvalues[0][0]
    permitted = plan.strategy.allowed[0][0]
    assert plan.value == pytest.approx(np.nanmin(q0[permitted]))


@pytest.mark.parametrize("name", sorted(DEMOS))
def test_drivability_checker_agrees(demo_synthesis, name):
    from commonroad_dc.feasibility.solution_checker import boundary_collision, obstacle_collision

    task, game, plan = demo_synthesis(name)
    traj = run_to_trajectory(game, plan.run)
    scenario, problems = read_scenario(task.source)
    solution = make_solution(task, traj)
    assert obstacle_collision(scenario, problems, solution) is False
    assert boundary_collision(scenario, problems, solution) is False


def test_planted_no_safe_strategy(tmp_path):
    task = load_task(write_blocked_road(tmp_path, speed=20.0))
    plan = synthesize(TimedGame.from_task(task, "default", horizon=6))
    assert plan.verdict == NO_SAFE_PLAN and plan.safe == NOT_SATISFIED and plan.run is None


def test_budget_and_time_limit_are_inconclusive(demo_dir):
    task = load_task(demo_dir["tjunction"])
    game = TimedGame.from_task(task, "default", horizon=8)
    plan = synthesize(game, Limits(max_states=1000))
    assert plan.verdict == PLAN_INCONCLUSIVE and plan.stats.stopped_by == "state budget"
    assert 0 < plan.stats.states <= 1000 and plan.stats.transitions > 0  # the budget counts stored states exactly
    plan = synthesize(game, Limits(time_limit=0.0))
    assert plan.verdict == PLAN_INCONCLUSIVE and plan.stats.stopped_by == "time limit"


def test_goal_not_reachable_under_safe_is_reported(tmp_path):
    task = load_task(write_blocked_road(tmp_path, speed=4.0))
    plan = synthesize(TimedGame.from_task(task, "unicycle", horizon=5))
    assert plan.safe == SATISFIED
    assert plan.goal_guaranteed == NOT_SATISFIED and plan.goal_possible == NOT_SATISFIED
    assert plan.run is not None and plan.run.goal_step is None


def test_time_cost_and_user_reward(demo_dir):
    task = load_task(demo_dir["overtake"])
    game = TimedGame(task, DEMOS["overtake"].options())
    graph = explore(game)
    safe = solve(graph, "A[] safe")
    t_opt = optimize(graph, "time", under=safe.strategy)
    assert t_opt.value <= game.horizon * game.period + 1e-9
    # a user reward: the ego's x position at the end of each period, maximised
    reward = optimize(graph, lambda g, t, q: g.ego_real(q)[:, 0], minimize=False, under=safe.strategy)
    greedy_x = reward.value
    assert greedy_x > 0
