"""Routes into side lanelets: a goal in a parking lanelet beside the lane, reached by a lane change only."""
from __future__ import annotations

import numpy as np
import pytest
import shapely
from commonroad.scenario.lanelet import LaneletType

from commonupproad.engine.planner import RecedingPlanner
from commonupproad.engine.verdict import GOAL_REACHED
from commonupproad.scenario import load_task
from commonupproad.scenario.route import route_for_file

from receding_roads import side_lanelet_road


def _valid(path, task, trajectory):
    from commonupproad.commonroad.files import make_solution
    from commonupproad.commonroad.validation import validate
    from commonupproad.scenario.loader import read_scenario

    scenario, problems = read_scenario(path)
    return validate(scenario, problems, make_solution(task, trajectory))


def _in_side_lanelet(path, trajectory) -> bool:
    from commonupproad.scenario.loader import read_scenario

    scenario, _ = read_scenario(path)
    side = scenario.lanelet_network.find_lanelet_by_id(200).polygon.shapely_object
    x, y = trajectory.states[-1, 0], trajectory.states[-1, 1]
    return bool(side.buffer(1e-6).contains(shapely.Point(x, y)))


@pytest.mark.parametrize("kind", [LaneletType.PARKING, LaneletType.SHOULDER])
def test_route_enters_a_side_lanelet_of_either_type_from_its_neighbour(tmp_path, kind):
    """The route's lanelet sequence enters the side lanelet from its neighbour (not by successors), whether the
    side lanelet is a parking lanelet or a shoulder (the route planner's lanelet types)."""
    path = side_lanelet_road(tmp_path / "side.xml", linked=True, side_type=kind)
    route = route_for_file(path, task=load_task(path))
    assert route.lanelet_ids == (100, 102, 200) and route.goal_s is not None


# the planner sees the same route and road for both types (above): the shoulder's plan is the slow suite's
@pytest.mark.parametrize("kind", [LaneletType.PARKING, pytest.param(LaneletType.SHOULDER, marks=pytest.mark.slow)])
def test_route_changes_lanes_into_a_side_lanelet(tmp_path, kind):
    """The route's lanelet sequence enters the side lanelet from its neighbour (not by successors), and the plan
    parks in it: CommonRoad's checker accepts the solution."""
    path = side_lanelet_road(tmp_path / "side.xml", linked=True, side_type=kind)
    task = load_task(path)
    route = route_for_file(path, task=task)
    assert route.lanelet_ids == (100, 102, 200) and route.goal_s is not None
    result = RecedingPlanner().plan(task)
    assert result.verdict == GOAL_REACHED, result.notes
    assert _in_side_lanelet(path, result.trajectory)
    assert 0.0 <= result.trajectory.states[-1, 3] <= 2.0
    report = _valid(path, task, result.trajectory)
    assert report.valid, report.to_text()


@pytest.mark.slow
def test_a_side_lanelet_without_a_route_is_reached_by_the_goal_distance(tmp_path):
    """A side lanelet that only touches the lane (no neighbour link): the route planner finds no lanelet
    sequence into it, the plan is guided by the distance to the goal area and still parks there."""
    path = side_lanelet_road(tmp_path / "side.xml", linked=False)
    task = load_task(path)
    with pytest.raises(Exception):
        route_for_file(path, task=task)
    result = RecedingPlanner().plan(task)
    assert result.verdict == GOAL_REACHED, result.notes
    assert any("route" in n for n in result.notes)  # the missing route is said
    assert _in_side_lanelet(path, result.trajectory)
    report = _valid(path, task, result.trajectory)
    assert report.valid, report.to_text()
    assert np.all(np.diff(result.trajectory.time_steps) == 1)
