"""A project-authored one-lane road blocked by a wall-like obstacle (engine test fixture)."""
from pathlib import Path

import numpy as np
from commonroad.common.file_writer import CommonRoadFileWriter, OverwriteExistingFile
from commonroad.common.util import Interval
from commonroad.geometry.shape import Rectangle
from commonroad.planning.goal import GoalRegion
from commonroad.planning.planning_problem import PlanningProblem, PlanningProblemSet
from commonroad.scenario.lanelet import Lanelet, LaneletNetwork
from commonroad.scenario.obstacle import ObstacleType, StaticObstacle
from commonroad.scenario.scenario import Scenario, ScenarioID
from commonroad.scenario.state import CustomState, InitialState

from commonupproad._quiet import quiet_commonroad


def write_blocked_road(directory: Path, speed: float, block_x: float = 30.0) -> Path:
    sc = Scenario(0.1, ScenarioID(country_id="ZAM", map_name="CURBlocked", map_id=1))
    left = np.array([[0.0, 1.75], [200.0, 1.75]])
    right = np.array([[0.0, -1.75], [200.0, -1.75]])
    sc.add_objects(LaneletNetwork.create_from_lanelet_list([Lanelet(left, (left + right) / 2, right, 1)]))
    sc.add_objects(StaticObstacle(
        2, ObstacleType.ROAD_BOUNDARY, Rectangle(1.0, 3.5),
        InitialState(time_step=0, position=np.array([block_x, 0.0]), orientation=0.0, velocity=0.0,
                     yaw_rate=0.0, slip_angle=0.0, acceleration=0.0)))
    goal = CustomState(time_step=Interval(0, 100), position=Rectangle(10.0, 3.5, np.array([60.0, 0.0]), 0.0))
    init = InitialState(time_step=0, position=np.array([5.0, 0.0]), orientation=0.0, velocity=speed,
                        yaw_rate=0.0, slip_angle=0.0, acceleration=0.0)
    pps = PlanningProblemSet([PlanningProblem(3, init, GoalRegion([goal]))])
    path = Path(directory) / f"blocked_{speed:g}.xml"
    with quiet_commonroad():
        CommonRoadFileWriter(sc, pps, "test", "test", "test", set()).write_to_file(
            str(path), OverwriteExistingFile.ALWAYS)
    return path
