"""Small straight-road scenarios authored with commonroad-io for the receding-horizon tests."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from commonroad.common.file_writer import CommonRoadFileWriter, OverwriteExistingFile
from commonroad.common.util import AngleInterval, Interval
from commonroad.geometry.shape import Rectangle
from commonroad.planning.goal import GoalRegion
from commonroad.planning.planning_problem import PlanningProblem, PlanningProblemSet
from commonroad.scenario.lanelet import Lanelet, LaneletType
from commonroad.scenario.obstacle import ObstacleType, StaticObstacle
from commonroad.scenario.scenario import Scenario, ScenarioID
from commonroad.scenario.state import CustomState, InitialState

WIDTH = 4.0


def straight_road(path: Path, length: float, v0: float, goal_x: tuple[float, float], goal_steps: tuple[int, int],
                  wall_x: float | None = None, name: str = "ZAM_Receding-1_1_T-1") -> Path:
    """One straight lanelet along x, ego at x=5 with speed v0, goal box over goal_x in goal_steps,
    optionally a static wall across the lane at wall_x."""
    sc = Scenario(0.1, ScenarioID.from_benchmark_id(name, "2020a"))
    left = np.array([[0.0, WIDTH / 2], [length, WIDTH / 2]])
    right = np.array([[0.0, -WIDTH / 2], [length, -WIDTH / 2]])
    sc.lanelet_network.add_lanelet(Lanelet(left, 0.5 * (left + right), right, 100,
                                           lanelet_type={LaneletType.URBAN}))
    if wall_x is not None:
        sc.add_objects(StaticObstacle(sc.generate_object_id(), ObstacleType.PARKED_VEHICLE, Rectangle(1.0, WIDTH),
                                      InitialState(time_step=0, position=np.array([wall_x, 0.0]), orientation=0.0,
                                                   velocity=0.0, yaw_rate=0.0, slip_angle=0.0, acceleration=0.0)))
    return _write_lane_problem(sc, path, 5.0, v0, goal_x, goal_steps)


def two_lane_road(path: Path, length: float, v0: float, parked_x: float, goal_x: tuple[float, float],
                  goal_steps: tuple[int, int], goal_y: float = 0.0, goal_width: float = 2 * WIDTH,
                  name: str = "ZAM_Receding-2_1_T-1") -> Path:
    """Two same-direction lanes along x (right lane y in [-WIDTH, 0], left lane [0, WIDTH]); the ego at
    x=5 in the right lane with speed v0, a parked car in the right lane at ``parked_x``; goal box over
    ``goal_x`` centred at ``goal_y``."""
    sc = Scenario(0.1, ScenarioID.from_benchmark_id(name, "2020a"))
    ys = (-WIDTH, 0.0, WIDTH)
    for i, lid in enumerate((100, 101)):
        left = np.array([[0.0, ys[i + 1]], [length, ys[i + 1]]])
        right = np.array([[0.0, ys[i]], [length, ys[i]]])
        sc.lanelet_network.add_lanelet(Lanelet(
            left, 0.5 * (left + right), right, lid, adjacent_left=101 if lid == 100 else None,
            adjacent_left_same_direction=True if lid == 100 else None,
            adjacent_right=100 if lid == 101 else None, adjacent_right_same_direction=True if lid == 101 else None,
            lanelet_type={LaneletType.URBAN}))
    sc.add_objects(StaticObstacle(sc.generate_object_id(), ObstacleType.PARKED_VEHICLE, Rectangle(4.5, 2.0),
                                  InitialState(time_step=0, position=np.array([parked_x, -WIDTH / 2]),
                                               orientation=0.0, velocity=0.0, yaw_rate=0.0, slip_angle=0.0,
                                               acceleration=0.0)))
    init = InitialState(time_step=0, position=np.array([5.0, -WIDTH / 2]), orientation=0.0, velocity=v0,
                        yaw_rate=0.0, slip_angle=0.0, acceleration=0.0)
    gx0, gx1 = goal_x
    goal = GoalRegion([CustomState(time_step=Interval(*goal_steps),
                                   position=Rectangle(gx1 - gx0, goal_width, np.array([(gx0 + gx1) / 2, goal_y])),
                                   orientation=AngleInterval(-0.5, 0.5))])
    pps = PlanningProblemSet([PlanningProblem(1000, init, goal)])
    CommonRoadFileWriter(sc, pps, author="t", affiliation="t", source="t", tags=set()).write_to_file(
        str(path), OverwriteExistingFile.ALWAYS)
    return path


def follower_road(path: Path, length: float = 220.0, ego_x: float = 30.0, v0: float = 10.0,
                  follower_x: float = 5.0, follower_v: float = 14.0, goal_x: tuple[float, float] = (150.0, 170.0),
                  goal_steps: tuple[int, int] = (0, 120), steps: int = 120, lanes: int = 2,
                  name: str = "ZAM_Follower-1_1_T-1", wall_x: float | None = None) -> Path:
    """``lanes`` same-direction lanes along x (the right one y in [-WIDTH, 0]); the ego in the right lane at
    ``ego_x`` with speed ``v0``; a car *behind it in the same lane* at ``follower_x`` driving on at
    ``follower_v`` (a trajectory prediction of ``steps`` time steps); the goal box spans every lane.
    ``wall_x``: a static wall across every lane there (the ego boxed in between it and the car)."""
    from commonroad.prediction.prediction import TrajectoryPrediction
    from commonroad.scenario.obstacle import DynamicObstacle
    from commonroad.scenario.trajectory import Trajectory

    sc = Scenario(0.1, ScenarioID.from_benchmark_id(name, "2020a"))
    ys = [-WIDTH + i * WIDTH for i in range(lanes + 1)]
    ids = [100 + i for i in range(lanes)]
    for i, lid in enumerate(ids):
        left = np.array([[0.0, ys[i + 1]], [length, ys[i + 1]]])
        right = np.array([[0.0, ys[i]], [length, ys[i]]])
        sc.lanelet_network.add_lanelet(Lanelet(
            left, 0.5 * (left + right), right, lid,
            adjacent_left=ids[i + 1] if i + 1 < lanes else None,
            adjacent_left_same_direction=True if i + 1 < lanes else None,
            adjacent_right=ids[i - 1] if i > 0 else None, adjacent_right_same_direction=True if i > 0 else None,
            lanelet_type={LaneletType.URBAN}))
    y = -WIDTH / 2
    states = [CustomState(time_step=t, position=np.array([follower_x + follower_v * 0.1 * t, y]), orientation=0.0,
                          velocity=follower_v) for t in range(1, steps + 1)]
    shape = Rectangle(4.5, 1.8)
    sc.add_objects(DynamicObstacle(sc.generate_object_id(), ObstacleType.CAR, shape,
                                   InitialState(time_step=0, position=np.array([follower_x, y]), orientation=0.0,
                                                velocity=follower_v, yaw_rate=0.0, slip_angle=0.0,
                                                acceleration=0.0),
                                   TrajectoryPrediction(Trajectory(1, states), shape)))
    if wall_x is not None:
        sc.add_objects(StaticObstacle(sc.generate_object_id(), ObstacleType.ROAD_BOUNDARY,
                                      Rectangle(1.0, lanes * WIDTH),
                                      InitialState(time_step=0, position=np.array([wall_x, ys[0] + lanes * WIDTH / 2]),
                                                   orientation=0.0, velocity=0.0, yaw_rate=0.0, slip_angle=0.0,
                                                   acceleration=0.0)))
    init = InitialState(time_step=0, position=np.array([ego_x, y]), orientation=0.0, velocity=v0, yaw_rate=0.0,
                        slip_angle=0.0, acceleration=0.0)
    gx0, gx1 = goal_x
    goal = GoalRegion([CustomState(time_step=Interval(*goal_steps),
                                   position=Rectangle(gx1 - gx0, lanes * WIDTH,
                                                      np.array([(gx0 + gx1) / 2, -WIDTH + lanes * WIDTH / 2])),
                                   orientation=AngleInterval(-0.5, 0.5))])
    pps = PlanningProblemSet([PlanningProblem(1000, init, goal)])
    CommonRoadFileWriter(sc, pps, author="t", affiliation="t", source="t", tags=set()).write_to_file(
        str(path), OverwriteExistingFile.ALWAYS)
    return path


def _launch(x0: float, start: int, accel: float, v_max: float, steps: int, dt: float = 0.1) -> list[tuple]:
    """(time step, x, v) of a car standing at ``x0`` until ``start``, then accelerating at ``accel`` to ``v_max``."""
    out, x, v = [], x0, 0.0
    for t in range(1, steps + 1):
        if t > start:
            a = min(accel, (v_max - v) / dt)
            x += v * dt + 0.5 * a * dt * dt
            v += a * dt
        out.append((t, x, v))
    return out


def queue_road(path: Path, length: float = 260.0, ego_x: float = 30.0, leader_x: float = 42.0,
               leader_start: int = 20, follower_x: float = 18.0, follower_start: int = 25, accel: float = 2.5,
               v_max: float = 12.0, follower_accel: float | None = None, goal_x: tuple[float, float] = (110.0, 150.0),
               goal_steps: tuple[int, int] = (60, 110), steps: int = 110, name: str = "ZAM_Queue-1_1_T-1") -> Path:
    """One lane along x (y in [-WIDTH/2, WIDTH/2]); the ego stands at ``ego_x`` in a queue: a car ahead at
    ``leader_x`` and one behind at ``follower_x``, each standing until its start step and then accelerating at
    ``accel`` (the follower at ``follower_accel``) to ``v_max``.  The follower's prediction drives through the
    ego's position, so standing still, or braking, is rammed; only leaving with the queue is safe."""
    from commonroad.prediction.prediction import TrajectoryPrediction
    from commonroad.scenario.obstacle import DynamicObstacle
    from commonroad.scenario.trajectory import Trajectory

    sc = Scenario(0.1, ScenarioID.from_benchmark_id(name, "2020a"))
    left = np.array([[0.0, WIDTH / 2], [length, WIDTH / 2]])
    right = np.array([[0.0, -WIDTH / 2], [length, -WIDTH / 2]])
    sc.lanelet_network.add_lanelet(Lanelet(left, 0.5 * (left + right), right, 100, lanelet_type={LaneletType.URBAN}))
    shape = Rectangle(4.5, 1.8)
    for x0, start, a in ((leader_x, leader_start, accel), (follower_x, follower_start, follower_accel or accel)):
        states = [CustomState(time_step=t, position=np.array([x, 0.0]), orientation=0.0, velocity=v)
                  for t, x, v in _launch(x0, start, a, v_max, steps)]
        sc.add_objects(DynamicObstacle(sc.generate_object_id(), ObstacleType.CAR, shape,
                                       InitialState(time_step=0, position=np.array([x0, 0.0]), orientation=0.0,
                                                    velocity=0.0, yaw_rate=0.0, slip_angle=0.0, acceleration=0.0),
                                       TrajectoryPrediction(Trajectory(1, states), shape)))
    return _write_lane_problem(sc, path, ego_x, 0.0, goal_x, goal_steps)


def _write_lane_problem(sc, path: Path, ego_x: float, v0: float, goal_x, goal_steps) -> Path:
    """Writes ``sc`` with one planning problem: start at (ego_x, 0) heading +x at ``v0``, the goal a
    rectangle over x in ``goal_x`` across the lane within the time steps ``goal_steps``."""
    init = InitialState(time_step=0, position=np.array([ego_x, 0.0]), orientation=0.0, velocity=v0, yaw_rate=0.0,
                        slip_angle=0.0, acceleration=0.0)
    gx0, gx1 = goal_x
    goal = GoalRegion([CustomState(time_step=Interval(*goal_steps),
                                   position=Rectangle(gx1 - gx0, WIDTH, np.array([(gx0 + gx1) / 2, 0.0])),
                                   orientation=AngleInterval(-0.5, 0.5))])
    pps = PlanningProblemSet([PlanningProblem(1000, init, goal)])
    CommonRoadFileWriter(sc, pps, author="t", affiliation="t", source="t", tags=set()).write_to_file(
        str(path), OverwriteExistingFile.ALWAYS)
    return path


def side_lanelet_road(path: Path, linked: bool = True, side_type: LaneletType = LaneletType.PARKING,
                      v0: float = 8.0, name: str = "ZAM_Side-1_1_T-1") -> Path:
    """A lane along x (lanelet 100 over x in [0, 80], its successor 102 over [80, 160], y in [-WIDTH, 0]) and a
    side lanelet 200 (type ``side_type``, 2.5 m wide) along the right of 102 over x in [80, 130]; with
    ``linked`` it is 102's right neighbour (same direction), else it only touches 102.  The ego starts at x=5
    in the lane at ``v0``; the goal is in the side lanelet (x in [107.5, 122.5]) at 0-2 m/s by time step 200:
    reachable from the lane by a lane change only, never by successors."""
    sc = Scenario(0.1, ScenarioID.from_benchmark_id(name, "2020a"))

    def lane(lid, x0, x1, y0, y1, **kw):
        left, right = np.array([[x0, y1], [x1, y1]]), np.array([[x0, y0], [x1, y0]])
        return Lanelet(left, 0.5 * (left + right), right, lid, **kw)

    side_y = (-WIDTH - 2.5, -WIDTH)
    sc.lanelet_network.add_lanelet(lane(100, 0.0, 80.0, -WIDTH, 0.0, successor=[102],
                                        lanelet_type={LaneletType.URBAN}))
    link = dict(adjacent_right=200, adjacent_right_same_direction=True) if linked else {}
    sc.lanelet_network.add_lanelet(lane(102, 80.0, 160.0, -WIDTH, 0.0, predecessor=[100],
                                        lanelet_type={LaneletType.URBAN}, **link))
    link = dict(adjacent_left=102, adjacent_left_same_direction=True) if linked else {}
    sc.lanelet_network.add_lanelet(lane(200, 80.0, 130.0, *side_y, lanelet_type={side_type}, **link))
    init = InitialState(time_step=0, position=np.array([5.0, -WIDTH / 2]), orientation=0.0, velocity=v0,
                        yaw_rate=0.0, slip_angle=0.0, acceleration=0.0)
    goal = GoalRegion([CustomState(time_step=Interval(0, 200), velocity=Interval(0.0, 2.0),
                                   position=Rectangle(15.0, 2.5, np.array([115.0, sum(side_y) / 2])),
                                   orientation=AngleInterval(-0.5, 0.5))])
    pps = PlanningProblemSet([PlanningProblem(1000, init, goal)])
    CommonRoadFileWriter(sc, pps, author="t", affiliation="t", source="t", tags=set()).write_to_file(
        str(path), OverwriteExistingFile.ALWAYS)
    return path


def curve_road(path: Path, radius: float, angle: float, v0: float, goal_steps: tuple[int, int],
               straight_in: float = 30.0, straight_out: float = 40.0, width: float = WIDTH,
               name: str = "ZAM_Curve-1_1_T-1") -> Path:
    """One lanelet: ``straight_in`` m along x, a left bend of ``radius`` m through ``angle`` rad, then
    ``straight_out`` m straight; the ego at x=5 heading +x at ``v0``, the goal a box over the last 20 m of the
    exit straight (across the lane, heading within 0.5 rad of the exit's) within the time steps ``goal_steps``."""
    step = 0.5
    centre = [np.array([x, 0.0]) for x in np.arange(0.0, straight_in, step)]
    heading = [0.0] * len(centre)
    n_arc = max(int(np.ceil(radius * angle / step)), 2)
    for a in np.linspace(0.0, angle, n_arc + 1):
        centre.append(np.array([straight_in + radius * np.sin(a), radius * (1.0 - np.cos(a))]))
        heading.append(a)
    end, direction = centre[-1], np.array([np.cos(angle), np.sin(angle)])
    for d in np.arange(step, straight_out + step / 2, step):
        centre.append(end + d * direction)
        heading.append(angle)
    centre = np.array(centre)
    normal = np.stack([-np.sin(heading), np.cos(heading)], axis=1)
    left, right = centre + 0.5 * width * normal, centre - 0.5 * width * normal
    sc = Scenario(0.1, ScenarioID.from_benchmark_id(name, "2020a"))
    sc.lanelet_network.add_lanelet(Lanelet(left, centre, right, 100, lanelet_type={LaneletType.URBAN}))
    init = InitialState(time_step=0, position=np.array([5.0, 0.0]), orientation=0.0, velocity=v0, yaw_rate=0.0,
                        slip_angle=0.0, acceleration=0.0)
    goal_centre = end + (straight_out - 10.0) * direction
    goal = GoalRegion([CustomState(time_step=Interval(*goal_steps),
                                   position=Rectangle(20.0, width, goal_centre, angle),
                                   orientation=AngleInterval(angle - 0.5, angle + 0.5))])
    pps = PlanningProblemSet([PlanningProblem(1000, init, goal)])
    CommonRoadFileWriter(sc, pps, author="t", affiliation="t", source="t", tags=set()).write_to_file(
        str(path), OverwriteExistingFile.ALWAYS)
    return path
