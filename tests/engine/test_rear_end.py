"""Vehicles from behind: by default the plan is collision-free against every obstacle, followers included, and
CommonRoad's checker agrees; the follower assumption is an explicit option with its own verdict."""
from __future__ import annotations

import json

import numpy as np
import pytest

from commonupproad.engine.receding import RecedingOptions, plan_receding
from commonupproad.engine.verdict import EXIT_ASSUMED, FOLLOWER_ASSUMPTION, Verdict
from commonupproad.errors import InputError
from commonupproad.scenario import load_task
from commonupproad.scenario.route import route_for_file

from independent import independent_check
from receding_roads import follower_road


def _checker(path, task, plan):
    from commonroad_dc.feasibility.solution_checker import valid_solution

    from commonupproad.commonroad.files import make_solution
    from commonupproad.scenario.loader import read_scenario

    scenario, problems = read_scenario(path)
    return valid_solution(scenario, problems, make_solution(task, plan.trajectory(task)))[0]


def test_default_plan_with_a_vehicle_from_behind_passes_the_checker(tmp_path):
    path = follower_road(tmp_path / "follower.xml")
    task = load_task(path)
    route = route_for_file(path, task=task)
    plan = plan_receding(task, route=route)
    assert plan.options.rear_end == "strict"
    assert plan.verdict == Verdict.GOAL_REACHED and plan.assumption is None and plan.safe
    independent_check(task, plan.trajectory(task))
    assert _checker(path, task, plan)


@pytest.mark.slow
def test_the_follower_assumption_is_named_in_its_verdict(tmp_path):
    """The Python API's side of the follower option (the command's side runs in the default tests)."""
    path = follower_road(tmp_path / "follower.xml")
    task = load_task(path)
    assumed = plan_receding(task, route=route_for_file(path, task=task), ropts=RecedingOptions(rear_end="follower"))
    assert assumed.verdict == Verdict.SAFE_UNDER_ASSUMPTION and not assumed.safe and assumed.has_trajectory
    assert assumed.assumption == FOLLOWER_ASSUMPTION and assumed.goal_time_step is not None
    assert any("follower assumption" in n for n in assumed.notes)


def test_one_lane_follower_the_strict_rule_never_claims_a_refuted_plan(tmp_path):
    """One lane, a faster car behind: a braking fail-safe is rammed, so a strict safe claim needs the ego to stay
    ahead of it; whatever the planner claims safe, the checker and shapely accept."""
    path = follower_road(tmp_path / "one.xml", lanes=1)
    task = load_task(path)
    plan = plan_receding(task, route=route_for_file(path, task=task))
    if plan.safe and plan.has_trajectory:
        independent_check(task, plan.trajectory(task))
        if plan.goal_time_step is not None:
            assert _checker(path, task, plan)
    else:
        assert plan.verdict in (Verdict.NO_SAFE_PLAN, Verdict.SAFE_GOAL_UNREACHABLE)


def test_plan_command_names_the_assumption_and_exits_4(tmp_path, capsys):
    from commonupproad.cli import main

    path = follower_road(tmp_path / "cli.xml")
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as exc:
        main(["plan", str(path), "--out", str(out), "--no-gif", "--no-plots", "--no-validate", "--rear-end",
              "follower"])
    assert exc.value.code == EXIT_ASSUMED
    report = json.loads((out / "report.json").read_text())
    assert report["verdict"] == "safe_under_assumption" and report["safe"] is False
    assert report["assumption"] == FOLLOWER_ASSUMPTION and report["receding"]["rear_end"] == "follower"
    assert "assumption" in capsys.readouterr().out and (out / "solution.xml").exists()


@pytest.mark.slow
def test_plan_command_uses_the_strict_rule_by_default(tmp_path):
    """The command's default run on the follower road (the Python API's default plan is checked above)."""
    from commonupproad.cli import main

    path = follower_road(tmp_path / "cli.xml")
    with pytest.raises(SystemExit) as exc:
        main(["plan", str(path), "--out", str(tmp_path / "o2"), "--no-gif", "--no-plots", "--no-validate"])
    assert exc.value.code == 0
    report = json.loads((tmp_path / "o2" / "report.json").read_text())
    assert report["verdict"] == "goal_reached" and report["safe"] and report["assumption"] is None
    assert report["receding"]["rear_end"] == "strict"


def test_rear_end_rule_is_validated():
    with pytest.raises(InputError):
        RecedingOptions(rear_end="polite").validate()


def test_verdicts():
    assert Verdict.GOAL_REACHED.safe and not Verdict.SAFE_UNDER_ASSUMPTION.safe
    assert Verdict.SAFE_UNDER_ASSUMPTION.has_trajectory and not Verdict.NO_SAFE_PLAN.has_trajectory
    assert json.dumps({"v": Verdict.NO_SAFE_PLAN}) == '{"v": "no_safe_plan"}' and f"{Verdict.INCONCLUSIVE}" == "inconclusive"
    assert [v.exit_code for v in (Verdict.GOAL_REACHED, Verdict.NO_SAFE_PLAN, Verdict.INCONCLUSIVE,
                                   Verdict.SAFE_UNDER_ASSUMPTION)] == [0, 1, 3, 4]
    assert np.isscalar(Verdict.GOAL_REACHED.exit_code)
