"""Plans back into CommonRoad: dense trajectory, scenario with the ego, Solution, checked by commonroad-dc."""
import math

import numpy as np
import pytest
from commonroad.common.file_reader import CommonRoadFileReader
from commonroad.common.solution import CommonRoadSolutionReader, VehicleModel, VehicleType

from commonupproad.commonroad.files import make_solution, write_scenario_with_plan, write_solution
from commonupproad.commonroad.trajectory import plan_to_trajectory
from commonupproad.dynamics.unicycle import unicycle_flow
from commonupproad.engine import SearchLimits, plan_safe
from commonupproad.game import GameConfig, DFSModel
from commonupproad.scenario import load_task, read_scenario
from commonupproad.scenario.demos import DEMOS


@pytest.fixture(scope="module", params=sorted(DEMOS))
def planned(request, demo_dir):
    name = request.param
    task = load_task(demo_dir[name])
    model = DFSModel(task, GameConfig(**DEMOS[name].dfs))
    result = plan_safe(model, SearchLimits(max_states=200_000))
    assert result.plan is not None
    return name, task, model, result.plan, plan_to_trajectory(model, result.plan)


def test_trajectory_follows_the_game(planned):
    _, task, model, plan, traj = planned
    k = model.config.period_steps
    real = model.real(plan.qstates)
    np.testing.assert_allclose(traj.states[::k], real)  # period ends are the rounded game states
    for t, a_idx in enumerate(plan.actions):
        for j in range(1, k):
            ref = unicycle_flow(*real[t], model.acc[a_idx], model.yaw[a_idx], j * task.dt)
            np.testing.assert_allclose(traj.states[t * k + j], ref, atol=1e-9)
    L = task.ego.vehicle.wheelbase
    moving = traj.states[:, 3] > 1e-6
    np.testing.assert_allclose(
        np.tan(traj.steering_angles[moving]) * traj.states[moving, 3] / L, traj.yaw_rates[moving], atol=1e-9)
    assert traj.goal_time_step is not None


def test_scenario_with_plan_round_trips(planned, tmp_path):
    name, task, model, plan, traj = planned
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
    _, task, model, plan, traj = planned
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

    _, task, model, plan, traj = planned
    scenario, problems = read_scenario(task.source)
    solution = make_solution(task, traj)
    assert obstacle_collision(scenario, problems, solution) is False
    assert boundary_collision(scenario, problems, solution) is False
