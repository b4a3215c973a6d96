"""Loader coverage the shared files lack: set-based predictions, circles, polygons, shape groups."""
import numpy as np
import pytest
from commonroad.common.file_writer import CommonRoadFileWriter, OverwriteExistingFile
from commonroad.common.util import Interval
from commonroad.geometry.shape import Circle, Polygon, Rectangle, ShapeGroup
from commonroad.planning.goal import GoalRegion
from commonroad.planning.planning_problem import PlanningProblem, PlanningProblemSet
from commonroad.prediction.prediction import Occupancy, SetBasedPrediction
from commonroad.scenario.lanelet import Lanelet, LaneletNetwork
from commonroad.scenario.obstacle import DynamicObstacle, ObstacleType, StaticObstacle
from commonroad.scenario.scenario import Scenario, ScenarioID
from commonroad.scenario.state import CustomState, InitialState

from commonupproad._quiet import quiet_commonroad
from commonupproad.scenario import ScenarioError, load_task
from commonupproad.scenario import shapes as sh


def _init(x, y, t=0):
    return InitialState(time_step=t, position=np.array([x, y]), orientation=0.0, velocity=0.0,
                        yaw_rate=0.0, slip_angle=0.0, acceleration=0.0)


@pytest.fixture
def shapes_file(tmp_path):
    sc = Scenario(0.1, ScenarioID(country_id="ZAM", map_name="CURShapes", map_id=1))
    left, right = np.array([[0.0, 2.0], [100.0, 2.0]]), np.array([[0.0, -2.0], [100.0, -2.0]])
    sc.add_objects(LaneletNetwork.create_from_lanelet_list([Lanelet(left, (left + right) / 2, right, 1)]))
    sc.add_objects(StaticObstacle(10, ObstacleType.CONSTRUCTION_ZONE, Circle(1.5), _init(20.0, 0.0)))
    tri = Polygon(np.array([[0.0, 0.0], [2.0, 0.0], [1.0, 1.5]]))
    sc.add_objects(StaticObstacle(11, ObstacleType.PILLAR, tri, _init(40.0, 0.0)))
    group = ShapeGroup([Rectangle(1.0, 1.0, np.array([0.0, 0.0])), Circle(0.5, np.array([3.0, 0.0]))])
    sc.add_objects(StaticObstacle(12, ObstacleType.PILLAR, group, _init(60.0, 1.0)))
    occ = [Occupancy(t, Rectangle(4.0 + t, 2.0, np.array([80.0 - t, 0.0]))) for t in range(1, 6)]
    sc.add_objects(DynamicObstacle(13, ObstacleType.UNKNOWN, Rectangle(4.0, 2.0), _init(80.0, 0.0),
                                   SetBasedPrediction(1, occ)))
    goal = GoalRegion([CustomState(time_step=Interval(3, 9), velocity=Interval(0.0, 5.0))])
    pps = PlanningProblemSet([
        PlanningProblem(20, _init(5.0, 0.0), goal),
        PlanningProblem(21, _init(7.0, 0.0), GoalRegion([CustomState(time_step=Interval(0, 4))])),
    ])
    path = tmp_path / "shapes.xml"
    with quiet_commonroad():
        CommonRoadFileWriter(sc, pps, "t", "t", "t", set()).write_to_file(str(path), OverwriteExistingFile.ALWAYS)
    return path


def test_shapes_at_their_poses(shapes_file):
    task = load_task(shapes_file)
    by_id = {o.id: o for o in task.static_obstacles}
    circle = by_id[10].shape
    assert isinstance(circle, sh.Circle) and circle.radius == 1.5 and circle.center == (20.0, 0.0)
    # the polygonal stand-in contains the true disc
    assert circle.to_shapely().covers(__import__("shapely").Point(20.0, 0.0).buffer(1.5, quad_segs=64))
    poly = by_id[11].shape
    assert isinstance(poly, sh.Polygon)
    assert poly.to_shapely().area == pytest.approx(1.5)
    assert poly.to_shapely().bounds[0] == pytest.approx(40.0)  # translated to its pose
    group = by_id[12].shape
    assert isinstance(group, sh.ShapeGroup) and len(group.shapes) == 2
    assert group.contains_point((63.0, 1.0)) and not group.contains_point((61.8, 1.0))
    assert by_id[10].obstacle_type == "constructionZone"


def test_set_based_prediction_keeps_given_occupancies(shapes_file):
    task = load_task(shapes_file)
    obs = task.dynamic_obstacles[0]
    assert obs.prediction == "set_based"
    assert [o.time_step for o in obs.occupancies] == [0, 1, 2, 3, 4, 5]
    assert obs.occupancy_at(3).length == pytest.approx(7.0)
    assert obs.occupancy_at(3).center == pytest.approx((77.0, 0.0))
    assert obs.occupancy_at(6) is None
    assert task.prediction_horizon == 5


def test_planning_problem_selection(shapes_file):
    assert load_task(shapes_file).ego.planning_problem_id == 20  # the first by default
    task = load_task(shapes_file, planning_problem_id=21)
    assert task.ego.initial_state.position == (7.0, 0.0)
    assert [p.id for p in task.planning_problems] == [20, 21]
    with pytest.raises(ScenarioError, match="no planning problem with id 22"):
        load_task(shapes_file, planning_problem_id=22)
    with pytest.raises(ScenarioError, match="unknown vehicle type"):
        load_task(shapes_file, vehicle_id=9)


def test_other_vehicle_types_use_official_parameters(shapes_file):
    task = load_task(shapes_file, vehicle_id=3)
    assert task.ego.vehicle.vehicle_type == "VW_VANAGON"
    assert task.ego.vehicle.length == pytest.approx(4.569)
