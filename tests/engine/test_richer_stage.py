"""A stage whose best run brakes hard is solved again with the richer action set: a tight bend at speed."""
from __future__ import annotations

import numpy as np
import pytest

from commonupproad.engine.receding import (GOAL_REACHED, RICHER, SAFE_NO_GOAL, RecedingOptions, _hardest_brake,
                                           _stage_options, plan_receding)
from commonupproad.errors import InputError
from commonupproad.game.options import preset
from commonupproad.game.timed_game import TimedGame
from commonupproad.planning import plan_options
from commonupproad.scenario import load_task
from commonupproad.scenario.route import route_for_file

from receding_roads import curve_road

#: one plan each, no retries: the stage's action set alone decides
ONCE = dict(retry_schedules=(), retry_horizons=(), retry_overrides=())


def _bend(tmp_path):
    """A 90-degree left bend of radius 6 m, 30 m ahead of the ego at 9 m/s; the goal 20-40 m past it by time
    step 70 (7 s)."""
    return curve_road(tmp_path / "bend.xml", radius=6.0, angle=np.pi / 2, v0=9.0, goal_steps=(40, 70))


def test_richer_action_set_takes_a_tight_bend_the_default_one_brakes_for(tmp_path):
    """In continuous time (plan's default) the default action set brakes so hard into the bend that the goal's
    window closes; retrying the braking stages with the richer action set reaches the goal, and CommonRoad's
    checker accepts the solution."""
    from commonupproad.commonroad.files import make_solution
    from commonupproad.commonroad.validation import validate
    from commonupproad.scenario.loader import read_scenario

    path = _bend(tmp_path)
    task = load_task(path)
    route = route_for_file(path, task=task)
    options, _ = plan_options()
    assert options.time == "continuous"
    default = plan_receding(task, options, route, RecedingOptions(richer_on_brake=False, **ONCE))
    assert default.verdict == SAFE_NO_GOAL, default.notes
    assert not any(st.steering_level == RICHER for st in default.stages)
    # the richer stages' state bound: none may be explored, and the plan is the default one
    bounded = plan_receding(task, options, route, RecedingOptions(richer_states=0, **ONCE))
    assert np.array_equal(bounded.states, default.states)
    richer = plan_receding(task, options, route, RecedingOptions(**ONCE))
    assert richer.verdict == GOAL_REACHED, richer.notes
    assert any(st.steering_level == RICHER for st in richer.stages)
    # the richer stages' actions are not in the default set: finer accelerations or more steering rates
    names = {a for st in richer.stages if st.steering_level == RICHER for a in st.actions}
    assert names and any(a.endswith(("acc-1.5", "acc-4.5", "acc-6", "acc+1", "acc-7.5")) or "0.4_" in a
                         for a in names)
    scenario, problems = read_scenario(path)
    report = validate(scenario, problems, make_solution(task, richer.trajectory(task)))
    assert report.valid, report.to_text()


def test_the_richer_action_set_refines_the_accelerations_and_steering(tmp_path):
    """fine=True: every acceleration of the stage plus the midpoints between neighbours, times the steering rates
    of escalation level 1 (or level 0's where level 1 adds none); _hardest_brake names the lowest braking."""
    task = load_task(_bend(tmp_path))
    opts = preset("default")
    ro = RecedingOptions()
    default = _stage_options(opts, task, 9.0, ro) or opts
    fine = _stage_options(opts, task, 9.0, ro, fine=True)
    accs = sorted({a for _, a in default.inputs})
    fine_accs = sorted({a for _, a in fine.inputs})
    mids = [round(0.5 * (a + b), 3) for a, b in zip(accs, accs[1:])]
    assert fine_accs == sorted(set(accs) | set(mids))
    rates, fine_rates = {r for r, _ in default.inputs}, {r for r, _ in fine.inputs}
    assert rates < fine_rates  # level 1: 0, +-r, +-3r, +-r_max
    assert len(fine.inputs) == len(fine_rates) * len(fine_accs)
    game = TimedGame(task, fine.with_(horizon=1))
    lowest = [i for i, (_, a) in enumerate(fine.inputs) if a == min(fine_accs)]
    assert all(_hardest_brake(game, i) for i in lowest)
    assert not any(_hardest_brake(game, i) for i, (_, a) in enumerate(fine.inputs) if a > min(fine_accs))
    with pytest.raises(InputError):
        RecedingOptions(richer_states=-1).validate()
    # at a speed where level 0 already has the preset's rate, the fine set keeps level 0's rates
    slow = _stage_options(opts, task, 1.0, ro, fine=True)
    assert {r for r, _ in slow.inputs} == {r for r, _ in (_stage_options(opts, task, 1.0, ro) or opts).inputs}


def test_the_richer_stages_wait_for_a_plan_that_misses_the_goal(tmp_path):
    """By default the first plan has no richer stage; the bend's first plan misses the goal, and the plan after
    it, with the first plan's options and the richer stages, reaches it (its note says so).  ``richer_first``
    plays them in the first plan already."""
    path = _bend(tmp_path)
    task = load_task(path)
    route = route_for_file(path, task=task)
    options, _ = plan_options()
    plan = plan_receding(task, options, route, RecedingOptions(**ONCE))
    assert plan.verdict == GOAL_REACHED
    assert any(st.steering_level == RICHER for st in plan.stages)
    assert any("retry 1 of 1 (richer_on_brake=True) reached the goal" in n for n in plan.notes), plan.notes
    first = plan_receding(task, options, route, RecedingOptions(richer_first=True, **ONCE))
    assert first.verdict == GOAL_REACHED and not any("retry" in n for n in first.notes)
    assert np.array_equal(first.states, plan.states)
    # a plan that reaches the goal without them plays none: the bend taken slowly, with time to spare
    easy = curve_road(tmp_path / "easy.xml", radius=6.0, angle=np.pi / 2, v0=4.0, goal_steps=(40, 200))
    task = load_task(easy)
    plan = plan_receding(task, options, route_for_file(easy, task=task), RecedingOptions(**ONCE))
    assert plan.verdict == GOAL_REACHED and not any(st.steering_level == RICHER for st in plan.stages)
    assert not any("retry" in n for n in plan.notes), plan.notes


def test_behind_schedule_compares_the_route_at_its_advisory_speed_with_the_time_left(tmp_path):
    """A stage is behind its schedule when the route at its advisory speed needs more than ``schedule_slack`` of
    the time left to the goal's last step: the same state is behind with a short window, not with a long one."""
    from commonupproad.engine.receding import _behind_schedule

    options, _ = plan_options()
    ro = RecedingOptions()
    verdicts = []
    for end in (30, 400):
        path = curve_road(tmp_path / f"bend{end}.xml", radius=6.0, angle=np.pi / 2, v0=9.0, goal_steps=(10, end))
        task = load_task(path)
        route = route_for_file(path, task=task)
        s0 = task.ego.initial_state
        real = np.array([s0.position[0], s0.position[1], 0.0, s0.velocity, s0.orientation])
        verdicts.append(_behind_schedule(task, route, ro, options, real, s0.time_step))
        assert not _behind_schedule(task, None, ro, options, real, s0.time_step)  # no route: never behind
    assert verdicts == [True, False]
