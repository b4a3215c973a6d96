"""The receding-horizon planner: far goals, the fail-safe restriction against traps, shared scenarios."""
from __future__ import annotations

import math

import numpy as np
import pytest

from commonupproad.engine.receding import (
    GOAL_REACHED,
    NO_SAFE_PLAN,
    SAFE_NO_GOAL,
    RecedingOptions,
    plan_receding,
)
from commonupproad.errors import InputError
from commonupproad.game.options import preset
from commonupproad.scenario import load_task
from commonupproad.scenario.route import route_for_file

from receding_roads import straight_road, two_lane_road


def _validate(path, task, plan):
    from commonupproad.commonroad.files import make_solution
    from commonupproad.commonroad.validation import validate
    from commonupproad.scenario.loader import read_scenario

    scenario, problems = read_scenario(path)
    return validate(scenario, problems, make_solution(task, plan.trajectory(task)))


def test_far_goal_is_reached_with_a_valid_solution(tmp_path):
    path = straight_road(tmp_path / "far.xml", 120.0, 10.0, (70.0, 90.0), (0, 150))
    task = load_task(path)
    ropts = RecedingOptions()
    plan = plan_receding(task, route=route_for_file(path, task=task), ropts=ropts)
    assert plan.verdict == GOAL_REACHED
    one_horizon = ropts.horizon * preset("default").period_steps
    assert plan.goal_time_step >= 3 * one_horizon  # the goal lay 3+ horizons away
    assert len([s for s in plan.stages if s.kind in ("planned", "goal")]) >= 3
    assert plan.fallbacks == 0
    report = _validate(path, task, plan)
    assert report.valid, report.to_text()
    # the committed trajectory is contiguous at dt
    assert np.array_equal(plan.time_steps, np.arange(plan.time_steps[0], plan.time_steps[-1] + 1))


def test_arriving_too_early_is_avoided(tmp_path):
    # 35 m at 10 m/s would arrive at step ~30; the goal opens only at step 60
    path = straight_road(tmp_path / "late.xml", 100.0, 10.0, (40.0, 60.0), (60, 80))
    task = load_task(path)
    plan = plan_receding(task, route=route_for_file(path, task=task))
    assert plan.verdict == GOAL_REACHED
    assert 60 <= plan.goal_time_step <= 80
    assert _validate(path, task, plan).valid


def test_failsafe_terminals_prevent_the_greedy_trap(tmp_path):
    # a wall across the lane at x = 60; the goal behind it is unreachable
    path = straight_road(tmp_path / "trap.xml", 120.0, 15.0, (80.0, 100.0), (0, 60), wall_x=60.0)
    task = load_task(path)
    route = route_for_file(path, task=task)
    naive = plan_receding(task, route=route, ropts=RecedingOptions(failsafe=False))
    assert naive.verdict == NO_SAFE_PLAN and naive.committed_steps > 0
    assert "trapped" in naive.notes[-1]
    safe = plan_receding(task, route=route, ropts=RecedingOptions())
    assert safe.verdict == SAFE_NO_GOAL  # stopped before the wall, never trapped
    # the game's own braking (-3 m/s^2) cannot stop in time, so stages fail and the guaranteed
    # continuation (the rest of the last plan, then the fail-safe manoeuvre) is executed instead
    assert safe.states[:, 0].max() + task.ego.vehicle.length / 2 < 59.5
    report = _validate(path, task, safe)
    assert report.passed("collision") and report.passed("road compliance") and report.passed(
        "kinematic feasibility"), report.to_text()


def test_options_are_validated():
    with pytest.raises(InputError):
        RecedingOptions(horizon=2, commit=3).validate()
    with pytest.raises(InputError):
        RecedingOptions(brake=-1.0).validate()


@pytest.mark.parametrize("name", ["DEU_Test-1_1_T-1", pytest.param("RUS_Bicycle-1_1_T-1", marks=pytest.mark.slow)])
def test_shared_scenarios_smoke(shared_dir, name):
    path = shared_dir / "scenarios" / "dev" / f"{name}.xml"
    task = load_task(path)
    plan = plan_receding(task, route=route_for_file(path, task=task))
    assert plan.verdict == GOAL_REACHED, plan.notes
    assert _validate(path, task, plan).valid


def test_plan_command_uses_the_receding_planner(tmp_path):
    import json

    from click.testing import CliRunner

    from commonupproad.cli import cli

    path = straight_road(tmp_path / "cli.xml", 120.0, 10.0, (70.0, 90.0), (0, 150))
    out = tmp_path / "out"
    res = CliRunner().invoke(cli, ["plan", str(path), "--out", str(out), "--no-gif", "--no-plots", "--no-validate",
                                   "--commit-steps", "2", "--json"])
    assert res.exit_code == 0, res.output
    report = json.loads((out / "report.json").read_text())
    assert report["engine"] == "receding" and report["goal_reached"]
    r = report["receding"]
    assert r["commit"] == 2 and r["committed_steps"] > 0 and r["stages"]
    assert all({"time_step", "seconds", "states", "start", "committed_steps"} <= set(s) for s in r["stages"])
    assert (out / "solution.xml").exists() and (out / "scenario_with_plan.xml").exists()
    from commonupproad.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["plan", str(path), "--out", str(out), "--commit-steps", "9"])
    assert exc.value.code == 2


def test_route_distance_to_the_goal_stretch_exit():
    from commonupproad.scenario.route import Route

    route = Route((1,), np.array([[0.0, 0.0], [100.0, 0.0]]), "regular", (40.0, 80.0))
    s = np.array([0.0, 50.0, 90.0])
    assert np.allclose(route.remaining(s), [40.0, 0.0, 10.0])
    assert np.allclose(route.remaining_exit(s), [80.0, 30.0, 0.0])
    assert np.allclose(route.remaining_exit(s, 0.0), route.remaining(s)[:2].tolist() + [0.0])
    assert np.allclose(route.remaining_exit(s, 15.0), [55.0, 5.0, 0.0])
    assert np.allclose(route.remaining_exit(s, 500.0), route.remaining_exit(s))  # capped at the stretch's end


def test_early_schedule_depth_into_a_long_goal_stretch(tmp_path):
    from commonupproad.engine.receding import GoalCost

    # goal box x in [20, 100], open from step 60: a state 10 m inside it at step 40 is early only when
    # the early schedule aims at the stretch's entry, not when it aims at its end
    path = straight_road(tmp_path / "long.xml", 120.0, 10.0, (20.0, 100.0), (60, 80))
    task = load_task(path)
    route = route_for_file(path, task=task)
    costs = {}
    for depth in (0.0, None):
        cost = GoalCost(task, route, RecedingOptions(early_depth=depth, velocity_weight=0.0,
                                                     orientation_weight=0.0))
        cost.reset(5.0, 0.0, 0)
        costs[depth] = float(cost(np.array([32.0]), np.array([0.0]), np.array([0.0]), np.array([10.0]), 40)[0])
    assert costs[None] == pytest.approx(0.0, abs=0.6)  # inside the stretch, on the late schedule
    assert costs[0.0] > costs[None] + 10.0


def test_arrival_fraction_moves_the_late_schedule(tmp_path):
    from commonupproad.engine.receding import GoalCost

    path = straight_road(tmp_path / "mid.xml", 120.0, 10.0, (80.0, 100.0), (50, 100))
    task = load_task(path)
    route = route_for_file(path, task=task)
    late = {}
    for frac in (0.0, 1.0):
        cost = GoalCost(task, route, RecedingOptions(arrive_fraction=frac, velocity_weight=0.0,
                                                     orientation_weight=0.0))
        cost.reset(5.0, 0.0, 0)
        late[frac] = float(cost(np.array([30.0]), np.array([0.0]), np.array([0.0]), np.array([10.0]), 40)[0])
    assert late[0.0] > late[1.0]  # aiming at the window's start, step 40 at x = 30 is further behind


def test_retry_schedules_are_reported_and_keep_the_first_plan(tmp_path):
    path = straight_road(tmp_path / "trap2.xml", 120.0, 15.0, (80.0, 100.0), (0, 60), wall_x=60.0)
    task = load_task(path)
    route = route_for_file(path, task=task)
    plan = plan_receding(task, route=route, ropts=RecedingOptions(retry_schedules=((None, 0.5),),
                                                                  retry_horizons=(1,),
                                                                  retry_overrides=((("hard_brake", 9.0),),)))
    assert plan.verdict == SAFE_NO_GOAL
    assert plan.options.early_depth == 0.0 and plan.options.horizon == 3  # the first plan is the one reported
    # the first plan's options with the richer stages (its stages brake hard for the wall), two schedules, one
    # period longer, an override
    assert plan.richer_skipped > 0 and "5 guidance schedule(s) tried" in plan.notes[0]
    assert plan.states[:, 0].max() + task.ego.vehicle.length / 2 < 59.5  # each plan is safe on its own
    single = plan_receding(task, route=route, ropts=RecedingOptions(retry_schedules=(), retry_horizons=(),
                                                                     retry_overrides=()))
    assert np.array_equal(single.states, plan.states)


def test_retries_are_bounded_by_explored_states_not_by_the_clock(tmp_path):
    path = straight_road(tmp_path / "trap3.xml", 120.0, 15.0, (80.0, 100.0), (0, 60), wall_x=60.0)
    task = load_task(path)
    route = route_for_file(path, task=task)
    none = plan_receding(task, route=route, ropts=RecedingOptions(retry_states=0))
    assert not any("guidance schedule(s) tried" in n for n in none.notes)  # the first plan's states used it up
    every = plan_receding(task, route=route, ropts=RecedingOptions(retry_time=None))
    ro = RecedingOptions()
    # the first plan, the same with the richer stages, the schedules, horizons and overrides: 9 by default
    n = 2 + len(ro.retry_schedules) + len(ro.retry_horizons) + len(ro.retry_overrides)
    assert f"{n} guidance schedule(s) tried" in every.notes[0]
    assert np.array_equal(none.states, every.states)


def test_a_tight_schedule_is_recognised_from_the_route(tmp_path):
    from commonupproad.engine.receding import _tight_schedule

    # a straight road: the advisory speed does not bind, the preset accelerates at 2 m/s^2 from 5 m/s; reaching
    # x = 100 (95 m ahead, the route's goal stretch starts about there) takes sqrt(25 + 4 * 95) / 2 - 5 / 2 s
    need = (math.sqrt(25.0 + 4.0 * 95.0) - 5.0) / 2.0
    for steps, tight in ((int(need * 10) - 5, True), (int(need * 10 / 0.9) + 10, False)):
        path = straight_road(tmp_path / f"s{steps}.xml", 130.0, 5.0, (100.0, 120.0), (0, steps))
        task = load_task(path)
        route = route_for_file(path, task=task)
        start = float(route.locate(np.array([5.0]), np.array([0.0]))[0][0])
        assert route.min_time(start, route.goal_s[0], 5.0, 4.0, 2.0) == pytest.approx(
            (math.sqrt(25.0 + 4.0 * (route.goal_s[0] - start)) - 5.0) / 2.0, rel=0.02)
        assert _tight_schedule(task, route, RecedingOptions(), preset("default")) is tight


def test_schedule_options_are_validated():
    with pytest.raises(InputError):
        RecedingOptions(escalation=((2, 0),)).validate()
    with pytest.raises(InputError):
        RecedingOptions(retry_horizons=(-1,)).validate()
    with pytest.raises(InputError, match="unknown option 'hardbrake'"):
        RecedingOptions(retry_overrides=((("hardbrake", 9.0),),)).validate()
    with pytest.raises(InputError):
        RecedingOptions(arrive_fraction=1.5).validate()
    with pytest.raises(InputError):
        RecedingOptions(early_depth=-1.0).validate()
    with pytest.raises(InputError):
        RecedingOptions(retry_states=-1).validate()
    with pytest.raises(InputError):
        RecedingOptions(schedule_slack=0.0).validate()


def test_escalated_steering_rates(tmp_path):
    from commonupproad.engine.receding import _steering_rates

    opts = preset("default")
    task = load_task(straight_road(tmp_path / "r.xml", 60.0, 5.0, (40.0, 50.0), (0, 40)))
    ro = RecedingOptions()
    r_max = float(np.max(np.abs(np.asarray(opts.inputs)[:, 0])))
    low = _steering_rates(opts, task, 20.0, ro, 0)
    r = low[-1]
    assert low == (-r, 0.0, r) and r < r_max
    rich = _steering_rates(opts, task, 20.0, ro, 1)
    assert rich == (-r_max, -round(3 * r, 3), -r, 0.0, r, round(3 * r, 3), r_max)
    assert _steering_rates(opts, task, 0.5, ro, 1) is None  # slow: level 0 already has r_max


def test_goal_off_the_road_is_reported_without_planning(tmp_path):
    path = two_lane_road(tmp_path / "off.xml", 100.0, 10.0, 60.0, (40.0, 50.0), (0, 80), goal_y=20.0,
                         goal_width=2.0)
    task = load_task(path)
    plan = plan_receding(task, route=None)
    assert plan.verdict == SAFE_NO_GOAL and plan.committed_steps == 0 and not plan.stages
    assert "outside the drivable area" in plan.notes[0] and "15.00 m" in plan.notes[0]


@pytest.mark.parametrize("name", ["BEL_Putte-10_2_T-1", "ZAM_Over-1_1"])
def test_escalation_on_shared_scenarios(shared_dir, name):
    """BEL_Putte needs the escalated steering rates at the first stage (13.6 m/s into a tight curve);
    ZAM_Over (a parked car blocks the lane 30 m ahead at 20 m/s, the goal by 3 s) the horizon retry."""
    path = next(shared_dir.glob(f"scenarios/*/{name}.xml"))
    task = load_task(path)
    plan = plan_receding(task, route=route_for_file(path, task=task))
    assert plan.verdict == GOAL_REACHED
    if name.startswith("ZAM_Over"):  # a swerve around the blocking car: richer steering, longer stages
        assert plan.options.horizon == 4 and any(st.steering_level == 1 for st in plan.stages)
    else:
        assert plan.stages[0].steering_level == 1
        # braking is its only fail-safe manoeuvre: without escalation no first action stays on the road
        no_escalation = plan_receding(task, route=route_for_file(path, task=task),
                                      ropts=RecedingOptions(escalation=(), retry_horizons=(), manoeuvres=("brake",)))
        assert no_escalation.verdict == NO_SAFE_PLAN
    report = _validate(path, task, plan)
    assert report.valid, report.to_text()


def test_retries_the_clock_cuts_short_are_reported(tmp_path, monkeypatch):
    """A plan whose retries the clock decided (not started after ``retry_time``, or stopped by the time limit)
    says so: on a faster machine the same task may reach the goal."""
    import dataclasses

    import commonupproad.engine.receding as receding

    path = straight_road(tmp_path / "trap3.xml", 120.0, 15.0, (80.0, 100.0), (0, 60), wall_x=60.0)
    task = load_task(path)
    route = route_for_file(path, task=task)
    few = dict(retry_schedules=((None, 0.5),), retry_horizons=(), retry_overrides=())
    plan = plan_receding(task, route=route, ropts=RecedingOptions(**few))
    assert plan.verdict == SAFE_NO_GOAL and plan.limited_by is None  # every retry ran to its end
    late = plan_receding(task, route=route, ropts=RecedingOptions(**few, retry_time=1e-9))
    assert late.limited_by == "retry time" and "no retry started" in late.notes[0]
    assert np.array_equal(late.states, plan.states)
    real = receding._plan_once
    calls = []

    def retry_out_of_time(*args, **kwargs):
        p = real(*args, **kwargs)
        calls.append(p)
        return p if len(calls) == 1 else dataclasses.replace(p, verdict=receding.PLAN_INCONCLUSIVE,
                                                             stopped_by="time limit")

    monkeypatch.setattr(receding, "_plan_once", retry_out_of_time)
    cut = plan_receding(task, route=route, ropts=RecedingOptions(**few))
    assert len(calls) == 3 and cut.verdict == SAFE_NO_GOAL and cut.limited_by == "time limit"  # and the richer
    assert "cut short by the time limit" in cut.notes[0]


def test_steering_rates_from_the_curvature_ahead(tmp_path):
    """With curve_periods, the stage's rate turns the steering angle into the one the route's curve needs."""
    from commonupproad.engine.receding import _curve_rate, _steering_rates
    from commonupproad.scenario.route import Route

    opts = preset("default")
    task = load_task(straight_road(tmp_path / "r.xml", 60.0, 5.0, (40.0, 50.0), (0, 40)))
    period = opts.period_steps * task.dt
    a = np.linspace(0.0, np.pi / 2, 200)
    curve = Route((1,), np.vstack([[[-30.0, 0.0]], np.stack([15 * np.sin(a), 15 - 15 * np.cos(a)], axis=1)]),
                  "regular", None)
    real = np.array([-30.0, 0.0, 0.0, 10.0, 0.0])
    need = np.arctan(task.ego.vehicle.wheelbase / 15.0)
    assert _curve_rate(task, curve, real, 10.0, period) == pytest.approx(0.0, abs=1e-9)  # still straight ahead
    assert _curve_rate(task, curve, real, 40.0, period) == pytest.approx(need / period, rel=0.05)
    assert _curve_rate(task, None, real, 40.0, period) == 0.0
    speed_only = _steering_rates(opts, task, 10.0, RecedingOptions(), 0, curve, real)
    r_max = float(np.max(np.abs(np.asarray(opts.inputs)[:, 0])))
    near = np.array([-5.0, 0.0, 0.0, 10.0, 0.0])  # the curve within the stage's reach
    both = _steering_rates(opts, task, 10.0, RecedingOptions(curve_periods=1.0), 0, curve, near)
    assert speed_only[-1] < both[-1] == pytest.approx(min(r_max, need / period), abs=2e-3)
    with pytest.raises(InputError):
        RecedingOptions(curve_periods=0.0).validate()


def test_retries_reuse_the_stage_games_an_earlier_plan_solved(tmp_path, monkeypatch):
    """A retry whose stage starts where an earlier plan's did (same state, time step and options) gets that
    stage's graph and strategy without exploring it again, and plans exactly as it would have without them."""
    import commonupproad.engine.receding as receding

    path = straight_road(tmp_path / "trap4.xml", 120.0, 15.0, (80.0, 100.0), (0, 60), wall_x=60.0)
    task = load_task(path)
    route = route_for_file(path, task=task)
    explored = []
    real_explore = receding.explore
    monkeypatch.setattr(receding, "explore", lambda game, limits=None: explored.append(game.t0)
                        or real_explore(game, limits))
    ropts = RecedingOptions(retry_schedules=((None, 0.5),), retry_horizons=(), retry_overrides=())
    shared = plan_receding(task, route=route, ropts=ropts)
    n_shared = len(explored)
    explored.clear()
    monkeypatch.setattr(receding._StageCache, "get", lambda self, key: None)
    alone = plan_receding(task, route=route, ropts=ropts)
    assert "3 guidance schedule(s) tried" in shared.notes[0] and shared.notes == alone.notes  # and the richer
    assert np.array_equal(shared.states, alone.states) and shared.verdict == alone.verdict
    assert n_shared < len(explored)  # the retries' first stages (at least) were not explored again


def test_stage_cache_holds_a_bounded_number_of_states():
    from types import SimpleNamespace

    from commonupproad.engine.receding import _StageCache

    def graph(n):
        return (SimpleNamespace(stats=SimpleNamespace(states=n)), None, None)

    cache = _StageCache(max_states=10)
    cache.put("a", graph(6))
    cache.put("b", graph(3))
    cache.put("c", graph(4))  # 13 > 10: the oldest goes
    assert cache.get("a") is None and cache.get("b") is not None and cache.get("c") is not None
    cache.put("huge", graph(11))
    assert cache.get("huge") is None and cache.hits == 2
    assert cache.get(["unhashable"]) is None
