"""Plans back into CommonRoad: dense trajectory, scenario with the ego, Solution, checked by commonroad-dc."""
import math

import numpy as np
import pytest
from commonroad.common.file_reader import CommonRoadFileReader
from commonroad.common.solution import CommonRoadSolutionReader, VehicleModel, VehicleType

from commonupproad.commonroad.files import make_solution, write_scenario_with_plan, write_solution
from commonupproad.commonroad.trajectory import make_trajectory, run_to_trajectory
from commonupproad.scenario import load_task, read_scenario
from commonupproad.scenario.demos import DEMOS


@pytest.fixture(scope="module", params=sorted(DEMOS))
def planned(request, demo_synthesis):
    name = request.param
    task, game, result = demo_synthesis(name)
    assert result.run is not None
    return name, task, game, result.run, run_to_trajectory(game, result.run)


def test_trajectory_follows_the_game(planned):
    _, task, game, run, traj = planned
    k = game.k
    real = game.dynamics.pose(game.ego_real(run.qstates))
    np.testing.assert_allclose(traj.states[::k], np.column_stack(real))  # period ends are the rounded game states
    for t, a in enumerate(run.actions):
        sub = game.successors(run.qstates[t][None, :], t, keep_sub=True).sub[0, a, run.moves[t]]
        np.testing.assert_allclose(traj.states[t * k + 1: (t + 1) * k + 1], np.column_stack(game.dynamics.pose(sub)),
                                   atol=1e-9)
    assert traj.goal_time_step is not None
    np.testing.assert_array_equal(traj.time_steps, np.arange(game.t0, game.t0 + len(traj)))


def test_one_conversion_of_states_to_trajectories(planned):
    """make_trajectory is what every planner's trajectory goes through: differences, steering and the goal."""
    _, task, game, run, traj = planned
    x, y, th, v = traj.states.T
    again = make_trajectory(task, traj.time_steps, x, y, th, v, traj.steering_angles)
    np.testing.assert_allclose(again.accelerations, traj.accelerations)
    np.testing.assert_allclose(again.yaw_rates, traj.yaw_rates)
    assert again.goal_time_step == traj.goal_time_step
    np.testing.assert_allclose(np.diff(v) / task.dt, traj.accelerations[:-1])
    assert make_trajectory(task, traj.time_steps, x, y, th, v, goal_time_step=None).goal_time_step is None
    L = task.ego.vehicle.wheelbase
    plain = make_trajectory(task, traj.time_steps, x, y, th, v)
    moving = v > 1e-6
    np.testing.assert_allclose(np.tan(plain.steering_angles[moving]) * v[moving] / L, plain.yaw_rates[moving],
                               atol=1e-9)


def test_scenario_with_plan_round_trips(planned, tmp_path):
    name, task, game, run, traj = planned
    scenario, problems = read_scenario(task.source)
    n_before = len(scenario.dynamic_obstacles)
    ego_id = write_scenario_with_plan(scenario, problems, task, traj, tmp_path / "s.xml")
    sc2, pps2 = CommonRoadFileReader(str(tmp_path / "s.xml")).open()
    assert len(sc2.dynamic_obstacles) == n_before + 1
    ego = sc2.obstacle_by_id(ego_id)
    assert ego.obstacle_shape.length == pytest.approx(task.ego.vehicle.length)
    steps = [s.time_step for s in ego.prediction.trajectory.state_list]
    assert steps == list(range(int(traj.time_steps[0]) + 1, int(traj.time_steps[-1]) + 1))
    last = ego.prediction.trajectory.state_list[-1]
    np.testing.assert_allclose(last.position, traj.states[-1, :2])
    assert task.ego.planning_problem_id in pps2.planning_problem_dict
    # and our own loader sees the ego as an obstacle occupying every time step
    task2 = load_task(tmp_path / "s.xml")
    ego2 = next(o for o in task2.dynamic_obstacles if o.id == ego_id)
    assert [o.time_step for o in ego2.occupancies] == traj.time_steps.tolist()


def test_solution_file(planned, tmp_path):
    _, task, game, run, traj = planned
    path = write_solution(task, traj, tmp_path / "solution.xml")
    sol = CommonRoadSolutionReader.open(str(path))
    pps = sol.planning_problem_solutions[0]
    assert pps.planning_problem_id == task.ego.planning_problem_id
    assert pps.vehicle_model == VehicleModel.KS and pps.vehicle_type == VehicleType.BMW_320i
    states = pps.trajectory.state_list
    assert len(states) == len(traj)
    assert states[0].time_step == task.ego.initial_state.time_step
    assert str(sol.scenario_id) == task.scenario_id
    assert math.isclose(states[-1].velocity, traj.states[-1, 3], abs_tol=1e-9)
    assert make_solution(task, traj).planning_problem_solutions[0].cost_function.name == "WX1"


def test_drivability_checker_finds_no_collision(planned, tmp_path):
    """The CommonRoad drivability checker is an independent judge of obstacle and road-boundary safety."""
    from commonroad_dc.feasibility.solution_checker import boundary_collision, obstacle_collision

    _, task, game, run, traj = planned
    scenario, problems = read_scenario(task.source)
    solution = make_solution(task, traj)
    assert obstacle_collision(scenario, problems, solution) is False
    assert boundary_collision(scenario, problems, solution) is False
