"""The drivability checker's verdicts on our plans: KS plans are kinematically feasible for CommonRoad."""
import pytest

from commonupproad.commonroad.files import make_solution
from commonupproad.commonroad.trajectory import run_to_trajectory
from commonupproad.commonroad.validation import FAIL, PASS, validate
from commonupproad.engine import synthesize
from commonupproad.game import GameModel
from commonupproad.scenario import VehicleState, load_task, read_scenario
from commonupproad.scenario.demos import DEMOS


def _plan_and_validate(task, game):
    plan = synthesize(game)
    assert plan.run is not None
    traj = run_to_trajectory(game, plan.run)
    scenario, problems = read_scenario(task.source)
    return validate(scenario, problems, make_solution(task, traj))


def test_ks_plan_passes_every_check_but_the_goal(demo_dir):
    task = load_task(demo_dir["overtake"])
    # a short KS game from the planning problem's start: safe, kinematically feasible, goal not yet reached
    game = GameModel.from_task(task, "default", horizon=4)
    report = _plan_and_validate(task, game)
    verdicts = {c.name: c.verdict for c in report.checks}
    assert verdicts == {"collision": PASS, "continuous collision": PASS, "road compliance": PASS,
                        "kinematic feasibility": PASS, "goal reached": FAIL}
    assert not report.valid and report.road_boundary_method == "triangulation"  # triangle is a test extra
    obb = validate(*read_scenario(task.source), make_solution(task, run_to_trajectory(game, synthesize(game).run)),
                   road_boundary="obb_rectangles")
    assert {c.name: c.verdict for c in obb.checks}["road compliance"] == PASS
    assert obb.road_boundary_method == "obb_rectangles"


def test_unicycle_plan_is_flagged_kinematically_infeasible(demo_dir):
    task = load_task(demo_dir["overtake"])
    report = _plan_and_validate(task, GameModel.from_task(task, "unicycle", period_steps=8, horizon=6))
    verdicts = {c.name: c.verdict for c in report.checks}
    assert verdicts["collision"] == PASS and verdicts["road compliance"] == PASS and verdicts["goal reached"] == PASS
    assert verdicts["kinematic feasibility"] == FAIL  # yaw-rate jumps: the known limit of the unicycle models


def test_ks_short_plan_is_a_valid_commonroad_solution(demo_dir):
    """A KS plan that reaches the goal passes every check (the ego starts closer to the goal)."""
    task = load_task(demo_dir["overtake"])
    s = task.ego.initial_state
    start = VehicleState(10, (44.0, 0.0), 0.0, 9.0)  # past the parked car, before the goal area, at 1 s
    game = GameModel.from_task(task, "default", horizon=3, initial=start)
    plan = synthesize(game)
    assert plan.run is not None and plan.run.goal_step is not None
    traj = run_to_trajectory(game, plan.run)
    scenario, problems = read_scenario(task.source)
    pp = problems.planning_problem_dict[task.ego.planning_problem_id]
    pp.initial_state.position[:] = start.position  # the solution must start at the problem's initial state
    pp.initial_state.orientation = start.orientation
    pp.initial_state.time_step = start.time_step
    report = validate(scenario, problems, make_solution(task, traj))
    assert report.valid, report.to_text()


def test_without_triangle_the_obb_boundary_is_used(demo_dir, monkeypatch):
    from commonupproad.commonroad import validation

    monkeypatch.setattr(validation, "triangle_available", lambda: False)
    task = load_task(demo_dir["overtake"])
    report = _plan_and_validate(task, GameModel.from_task(task, "unicycle", period_steps=8, horizon=6))
    assert report.road_boundary_method == "obb_rectangles"
    assert {c.name: c.verdict for c in report.checks}["road compliance"] == PASS
    # and a plan that leaves the road is caught by the obb boundary too
    from commonupproad.commonroad.trajectory import EgoTrajectory
    import numpy as np

    n = 11
    states = np.column_stack([np.linspace(10, 20, n), np.linspace(0, 6, n), np.full(n, 0.5), np.full(n, 10.0)])
    off = EgoTrajectory(np.arange(n), states, np.zeros(n), np.zeros(n), np.zeros(n))
    scenario, problems = read_scenario(task.source)
    bad = validation.validate(scenario, problems, make_solution(task, off))
    assert {c.name: c.verdict for c in bad.checks}["road compliance"] == FAIL


def test_boundary_construction_loop_is_detected(tmp_path):
    """Inconsistent adjacency (ZAM_Tutorial's kind) makes the checker's lane-section walk circle forever;
    validate reports the road check as an error naming the lanelets instead of waiting for the time limit."""
    import numpy as np
    from commonroad.scenario.lanelet import Lanelet, LaneletNetwork

    from commonupproad.commonroad.validation import boundary_construction_loops

    def lane(lid, y0, y1, **adj):
        left, right = np.array([[0.0, y1], [50.0, y1]]), np.array([[0.0, y0], [50.0, y0]])
        return Lanelet(left, 0.5 * (left + right), right, lid, **adj)

    good = LaneletNetwork.create_from_lanelet_list([
        lane(1, 0.0, 3.0, adjacent_left=2, adjacent_left_same_direction=True),
        lane(2, 3.0, 6.0, adjacent_right=1, adjacent_right_same_direction=True)])
    assert boundary_construction_loops(good) is None
    # 2's right neighbour is 1 "in the opposite direction", and 1's left neighbour is 2, opposite too
    bad = LaneletNetwork.create_from_lanelet_list([
        lane(1, 0.0, 3.0, adjacent_left=2, adjacent_left_same_direction=False),
        lane(2, 3.0, 6.0, adjacent_right=1, adjacent_right_same_direction=False)])
    assert set(boundary_construction_loops(bad)) == {1, 2}


def test_tutorial_map_loop_reported_at_once(shared_dir):
    from commonupproad.commonroad.validation import ERROR

    path = shared_dir / "scenarios/paper/ZAM_Tutorial-1_2_T-1.xml"
    task = load_task(path)
    game = GameModel.from_task(task, "default", horizon=2)
    traj = run_to_trajectory(game, synthesize(game).run)
    report = validate(*read_scenario(path), make_solution(task, traj), time_limit=30)
    road = next(c for c in report.checks if c.name == "road compliance")
    assert road.verdict == ERROR and "does not terminate" in road.detail and "lanelets" in road.detail
    assert {c.name: c.verdict for c in report.checks}["collision"] == PASS


def _short_plan(demo_dir):
    task = load_task(demo_dir["overtake"])
    game = GameModel.from_task(task, "default", horizon=4)
    traj = run_to_trajectory(game, synthesize(game).run)
    return task, make_solution(task, traj)


@pytest.mark.parametrize("parts", [2, 3, 4])
def test_feasibility_parts_hold_every_transition_once(demo_dir, parts):
    from commonupproad.commonroad.validation import _feasibility_parts

    _, solution = _short_plan(demo_dir)
    states = solution.planning_problem_solutions[0].trajectory.state_list
    split = _feasibility_parts(solution, parts)
    assert len(split) == parts
    pairs = [(a.time_step, b.time_step) for part in split
             for a, b in zip(part.planning_problem_solutions[0].trajectory.state_list[:-1],
                             part.planning_problem_solutions[0].trajectory.state_list[1:])]
    assert pairs == [(a.time_step, b.time_step) for a, b in zip(states[:-1], states[1:])]
    for part in split:
        pps = part.planning_problem_solutions[0]
        assert pps.vehicle_model == solution.planning_problem_solutions[0].vehicle_model
        assert pps.trajectory.initial_time_step == pps.trajectory.state_list[0].time_step


@pytest.mark.parametrize("where", [0.2, 0.9])
def test_a_jump_in_any_part_fails_the_feasibility_check(demo_dir, where):
    """One teleporting state, early or late in the trajectory: the split check fails as the whole one does."""
    import numpy as np
    from commonroad_dc.feasibility import solution_checker as sc

    task, solution = _short_plan(demo_dir)
    states = solution.planning_problem_solutions[0].trajectory.state_list
    bad = states[int(where * (len(states) - 1))]
    bad.position = np.asarray(bad.position) + np.array([0.0, 1.5])  # 1.5 m sideways within 0.1 s
    scenario, problems = read_scenario(task.source)
    whole = all(ok for ok, _, _ in sc.solution_feasible(solution, scenario.dt, problems).values())
    assert not whole
    report = validate(scenario, problems, solution)
    assert {c.name: c.verdict for c in report.checks}["kinematic feasibility"] == FAIL


def test_prepared_validation_gives_the_same_verdicts(demo_dir):
    from commonupproad.commonroad.validation import PreparedValidation

    task, solution = _short_plan(demo_dir)
    scenario, problems = read_scenario(task.source)
    prepared = PreparedValidation(scenario, problems)
    report = prepared.start(solution).result()
    prepared.close()
    assert report == validate(scenario, problems, solution)
    unused = PreparedValidation(scenario, problems)
    unused.close()
    assert not unused._proc.is_alive()


def test_prepared_validation_made_before_the_scenario_reads_its_file(demo_dir):
    from commonupproad.commonroad.validation import PreparedValidation
    from commonupproad.errors import Error

    task, solution = _short_plan(demo_dir)
    scenario, problems = read_scenario(task.source)
    early = PreparedValidation()  # the checker loads before the scenario is known
    with pytest.raises(Error, match="load_scenario"):
        early.start(solution)
    early.load_scenario(task.source, scenario, problems)
    report = early.start(solution).result()
    early.close()
    assert report == validate(scenario, problems, solution)
    moved = solution.planning_problem_solutions[0].trajectory.state_list[5]
    moved.position = moved.position + 1.5  # off the lane and infeasible: the file's scenario judges it
    other = PreparedValidation()
    other.load_scenario(task.source, scenario, problems)
    assert not other.start(solution).result().valid
    other.close()
    unused = PreparedValidation()
    unused.close()  # ends at once, loading or not
    assert not unused._proc.is_alive()
