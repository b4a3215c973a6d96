"""Soundness against CommonRoad's own checker on the paper's scenarios: every safe plan the engine reports
has no collision and no road-boundary violation (the checker's obb_rectangles boundary: its triangulation
did not finish within minutes on ZAM_Tutorial), is kinematically feasible, and where it reaches the goal
passes every check."""
import functools
from pathlib import Path

import pytest

from commonupproad.commonroad.files import make_solution
from commonupproad.commonroad.trajectory import run_to_trajectory
from commonupproad.engine import Limits, synthesize
from commonupproad.game import GameModel
from commonupproad.scenario import load_task, read_scenario

SHARED = Path(__file__).resolve().parents[2].parent / "shared"
PAPER = sorted((SHARED / "scenarios/paper").glob("*.xml")) if SHARED.exists() else []


@functools.lru_cache(maxsize=None)
def planned(path: Path):
    """(task, game, plan) of the default preset on ``path``, synthesised once per test run."""
    task = load_task(path)
    game = GameModel.from_task(task, "default")
    return task, game, synthesize(game, Limits(max_states=2_000_000, time_limit=60))


@pytest.mark.skipif(not PAPER, reason="../shared is absent")
@pytest.mark.parametrize("path", PAPER, ids=[p.stem for p in PAPER])
def test_safe_plans_pass_the_drivability_checker(path):
    from commonupproad.commonroad.validation import PASS, validate

    task, game, plan = planned(path)
    if plan.run is None:
        pytest.skip(f"no safe plan: {plan.verdict}")
    traj = run_to_trajectory(game, plan.run)
    scenario, problems = read_scenario(path)
    solution = make_solution(task, traj)
    report = validate(scenario, problems, solution, time_limit=20)  # the checker's obb_rectangles boundary
    verdicts = {c.name: c.verdict for c in report.checks}
    assert verdicts["collision"] == PASS, report.to_text()
    road = next(c for c in report.checks if c.name == "road compliance")
    if road.verdict != PASS and ("did not finish" in road.detail or "does not terminate" in road.detail):
        # the checker's boundary construction never finishes on this map (ZAM_Tutorial): re-check with shapely
        from commonupproad.scenario.shapes import Rectangle

        veh = task.ego.vehicle
        for s in traj.states:
            assert task.road.drivable_area.covers(Rectangle(veh.length, veh.width, (s[0], s[1]), s[2]).shapely)
    else:
        assert road.verdict == PASS, report.to_text()
    assert verdicts["kinematic feasibility"] == PASS, report.to_text()
    if traj.goal_time_step is not None and road.verdict == PASS:
        assert report.valid, report.to_text()


def test_at_least_most_paper_files_have_safe_plans():
    if not PAPER:
        pytest.skip("../shared is absent")
    safe = sum(planned(p)[2].run is not None for p in PAPER)
    assert safe >= 7  # measured: 8 of 10 (ZAM_Ramp starts off the road, ZAM_Over cannot swerve)
