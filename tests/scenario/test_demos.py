"""The project's demo scenarios are well-formed CommonRoad."""
import numpy as np
import pytest
from commonroad.common.file_reader import CommonRoadFileReader

from commonupproad.errors import InputError
from commonupproad.scenario import load_task
from commonupproad.scenario.demos import DEMOS, write_demo


@pytest.mark.parametrize("name", sorted(DEMOS))
def test_left_bounds_are_on_the_left(demo_dir, name):
    task = load_task(demo_dir[name])
    for ll in task.road.lanelets:
        direction = np.diff(ll.center_vertices, axis=0)
        lateral = (ll.left_vertices - ll.right_vertices)[:-1]
        cross = direction[:, 0] * lateral[:, 1] - direction[:, 1] * lateral[:, 0]
        assert np.all(cross > 0), f"lanelet {ll.id}: left bound is not on the left"
        assert ll.polygon.is_valid and ll.polygon.area > 0


@pytest.mark.parametrize("name", sorted(DEMOS))
def test_demo_contents(demo_dir, name):
    scenario, problems = CommonRoadFileReader(str(demo_dir[name])).open()
    assert len(problems.planning_problem_dict) == 1
    assert len(scenario.dynamic_obstacles) >= 1
    task = load_task(demo_dir[name])
    assert task.dt == 0.1
    assert task.road.drivable_area.geom_type == "Polygon"
    # the ego starts on the road, clear of every obstacle
    from commonupproad.geometry import SafetyChecker

    s = task.ego.initial_state
    off, col = SafetyChecker(task).unsafe(np.array([[*s.position, s.orientation, s.velocity]]), s.time_step)
    assert not off[0] and not col[0]


def test_overtake_has_parked_and_oncoming_vehicles(demo_dir):
    task = load_task(demo_dir["overtake"])
    assert [o.obstacle_type for o in task.static_obstacles] == ["parkedVehicle"]
    oncoming = task.dynamic_obstacles[0]
    start, end = oncoming.occupancies[0].shape.center, oncoming.occupancies[-1].shape.center
    assert end[0] < start[0]  # drives against the ego's direction


def test_tjunction_has_crossing_traffic_and_left_turn(demo_dir):
    task = load_task(demo_dir["tjunction"])
    assert len(task.dynamic_obstacles) == 2
    assert task.ego.initial_state.orientation == pytest.approx(np.pi / 2, abs=1e-3)  # XML keeps 4 decimals
    goal_centre = task.goal.states[0].position.center
    assert goal_centre[0] < task.ego.initial_state.position[0]  # the goal lies to the left
    turn = task.road.lanelet(9)
    assert "intersection" in turn.lanelet_types


def test_unknown_demo(tmp_path):
    with pytest.raises(InputError, match="unknown demo"):
        write_demo("nope", tmp_path)
