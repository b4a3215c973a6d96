"""CommonRoad XML -> PlanningTask, with input validation at the boundary."""
from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Optional

import numpy as np
import shapely
from commonroad.common.file_reader import CommonRoadFileReader
from commonroad.common.reader.file_reader_xml import XMLFileReader
from commonroad.common.util import AngleInterval as CrAngleInterval
from commonroad.common.util import Interval as CrInterval
from commonroad.planning.planning_problem import PlanningProblem, PlanningProblemSet
from commonroad.prediction.prediction import SetBasedPrediction, TrajectoryPrediction
from commonroad.scenario.obstacle import DynamicObstacle as CrDynamicObstacle
from commonroad.scenario.obstacle import StaticObstacle as CrStaticObstacle
from commonroad.scenario.scenario import Scenario

from ..errors import ArgumentTypeError, InputError
from .._quiet import quiet_commonroad
from . import shapes as sh
from .task import (
    AngleInterval,
    DynamicObstacle,
    Ego,
    Goal,
    GoalState,
    Interval,
    Lanelet,
    Occupancy,
    PlanningProblemSummary,
    PlanningTask,
    Road,
    StaticObstacle,
    VehicleParameters,
    VehicleState,
)

#: CommonRoad vehicle types (commonroad-io's VehicleType) by id.
VEHICLE_TYPES = {1: "FORD_ESCORT", 2: "BMW_320i", 3: "VW_VANAGON", 4: "TRUCK"}
DEFAULT_VEHICLE_ID = 2


from .validate import ScenarioError, check_lanelet_network, check_task, check_xml  # noqa: E402


# -------------------------------------------------------------------- file level
class _ParsedXMLReader(XMLFileReader):
    """commonroad-io's XML reader (what ``CommonRoadFileReader`` uses for a ``.xml`` file) on the element tree
    :func:`read_scenario` has already parsed for its own checks, so the file is parsed once, not twice."""

    def __init__(self, path: Path, tree: ET.ElementTree):
        super().__init__(str(path))
        self._parsed = tree

    def _parse_file(self):
        self._tree = self._parsed


def read_scenario(path: str | Path) -> tuple[Scenario, PlanningProblemSet]:
    """Open a CommonRoad file with commonroad-io after checking it is one."""
    p = Path(path)
    if not p.exists():
        raise ScenarioError(f"scenario file not found: {p}")
    if not p.is_file():
        raise ScenarioError(f"scenario path is not a file: {p}")
    try:
        tree = ET.parse(p)
        root = tree.getroot()
    except ET.ParseError as exc:
        raise ScenarioError(f"{p}: not an XML file ({exc})") from None
    except OSError as exc:
        raise ScenarioError(f"{p}: cannot be read ({exc.strerror or exc})") from None
    if root.tag != "commonRoad":
        raise ScenarioError(f"{p}: not a CommonRoad file (root element <{root.tag}>, expected <commonRoad>)")
    check_xml(root, p)
    try:
        with quiet_commonroad():
            reader = _ParsedXMLReader(p, tree) if p.suffix == ".xml" else CommonRoadFileReader(str(p))
            return reader.open()
    except Exception as exc:  # commonroad-io raises anything from AssertionError to KeyError
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        msg = re.sub(r"^<[\w./]+>:\s*", "", msg)  # commonroad-io's "<Reader/method>: " prefix
        kind = "" if isinstance(exc, AssertionError) and msg else f"{type(exc).__name__}: "  # its checks assert
        raise ScenarioError(f"{p}: commonroad-io cannot read this scenario: {kind}{msg}") from None


def load_task(
    path: str | Path,
    planning_problem_id: Optional[int] = None,
    vehicle_id: int = DEFAULT_VEHICLE_ID,
    closing_tolerance: float = 0.01,
) -> PlanningTask:
    """Load one planning problem of a CommonRoad scenario as a PlanningTask.

    ``planning_problem_id`` defaults to the first planning problem in the file.
    ``vehicle_id`` is the CommonRoad vehicle type (2 = BMW 320i).
    """
    scenario, problems = read_scenario(path)
    return task_from_commonroad(scenario, problems, Path(path), planning_problem_id, vehicle_id, closing_tolerance)


def task_from_commonroad(
    scenario: Scenario,
    problems: PlanningProblemSet,
    source: Path,
    planning_problem_id: Optional[int] = None,
    vehicle_id: int = DEFAULT_VEHICLE_ID,
    closing_tolerance: float = 0.01,
) -> PlanningTask:
    pp_dict = problems.planning_problem_dict
    if not pp_dict:
        raise ScenarioError(f"{source}: the file has no planning problem")
    if planning_problem_id is None:
        planning_problem_id = next(iter(pp_dict))
    if planning_problem_id not in pp_dict:
        known = ", ".join(str(k) for k in pp_dict)
        raise ScenarioError(f"{source}: no planning problem with id {planning_problem_id} (the file has: {known})")
    if vehicle_id not in VEHICLE_TYPES:
        raise ScenarioError(f"unknown vehicle type id {vehicle_id} (known: 1-4)")
    pp = pp_dict[planning_problem_id]
    dt = float(scenario.dt)
    if not (math.isfinite(dt) and dt > 0):
        raise ScenarioError(f"{source}: dt = {dt}: must be a positive number of seconds")
    try:
        road = convert_road(scenario, closing_tolerance, source)
        static = tuple(convert_static(o) for o in scenario.static_obstacles)
        dynamic = tuple(convert_dynamic(o) for o in scenario.dynamic_obstacles)
        ego = Ego(pp.planning_problem_id, convert_initial_state(pp), vehicle_parameters(vehicle_id), dt)
        goal = convert_goal(pp)
    except (TypeError, ValueError, AttributeError) as exc:
        raise ScenarioError(f"{source}: unsupported scenario content: {exc}") from None
    task = PlanningTask(
        scenario_id=str(scenario.scenario_id),
        source=Path(source),
        dt=dt,
        road=road,
        static_obstacles=static,
        dynamic_obstacles=dynamic,
        ego=ego,
        goal=goal,
        planning_problems=tuple(summarize_problem(p) for p in pp_dict.values()),
    )
    check_task(task)
    return task


# -------------------------------------------------------------------------- road
def _enum_name(value) -> str:
    return str(getattr(value, "value", value))


def convert_road(scenario: Scenario, closing_tolerance: float, source: Path | str = "scenario") -> Road:
    lanelets = []
    for ll in scenario.lanelet_network.lanelets:
        lanelets.append(
            Lanelet(
                id=int(ll.lanelet_id),
                left_vertices=sh._readonly(ll.left_vertices),
                right_vertices=sh._readonly(ll.right_vertices),
                center_vertices=sh._readonly(ll.center_vertices),
                predecessors=tuple(int(i) for i in ll.predecessor),
                successors=tuple(int(i) for i in ll.successor),
                adjacent_left=None if ll.adj_left is None else int(ll.adj_left),
                adjacent_left_same_direction=ll.adj_left_same_direction if ll.adj_left is not None else None,
                adjacent_right=None if ll.adj_right is None else int(ll.adj_right),
                adjacent_right_same_direction=ll.adj_right_same_direction if ll.adj_right is not None else None,
                lanelet_types=tuple(sorted(_enum_name(t) for t in (ll.lanelet_type or ()))),
                line_marking_left=_enum_name(ll.line_marking_left_vertices),
                line_marking_right=_enum_name(ll.line_marking_right_vertices),
            )
        )
    check_lanelet_network(lanelets, Path(source))
    try:
        area = drivable_area(lanelets, closing_tolerance)
    except shapely.errors.GEOSException as exc:
        raise ScenarioError(f"{source}: the lanelets' polygons cannot be joined into a road: {exc}") from None
    return Road(tuple(lanelets), area, closing_tolerance)


def drivable_area(lanelets, closing_tolerance: float = 0.01) -> shapely.Geometry:
    """Union of lanelet polygons, with a morphological closing of ``closing_tolerance``.

    The closing fills numerical slivers between adjacent lanelets (narrower than
    2 * tolerance) without moving the outer road boundary by more than the
    tolerance at concave corners.
    """
    if not lanelets:
        return shapely.Polygon()
    raw = shapely.union_all([ll.polygon for ll in lanelets])
    if closing_tolerance <= 0:
        return raw
    closed = raw.buffer(closing_tolerance, join_style="mitre").buffer(-closing_tolerance, join_style="mitre")
    return shapely.union(closed, raw)  # the closing may shave float-level slivers off; keep every lanelet


# ----------------------------------------------------------------------- obstacles
def convert_static(obs: CrStaticObstacle) -> StaticObstacle:
    occ = obs.occupancy_at_time(obs.initial_state.time_step or 0)
    shape = occ.shape if occ is not None else obs.obstacle_shape
    return StaticObstacle(int(obs.obstacle_id), _enum_name(obs.obstacle_type), sh.from_commonroad(shape))


def convert_dynamic(obs: CrDynamicObstacle) -> DynamicObstacle:
    t0 = int(obs.initial_state.time_step)
    occupancies = []
    first = obs.occupancy_at_time(t0)
    if first is not None:
        occupancies.append(Occupancy(t0, sh.from_commonroad(first.shape)))
    pred = obs.prediction
    if isinstance(pred, TrajectoryPrediction):
        kind = "trajectory"
    elif isinstance(pred, SetBasedPrediction):
        kind = "set_based"
    elif pred is None:
        kind = "none"
    else:
        raise ArgumentTypeError(f"obstacle {obs.obstacle_id}: unsupported prediction {type(pred).__name__}")
    if pred is not None:
        for occ in pred.occupancy_set:
            if int(occ.time_step) != t0:
                occupancies.append(Occupancy(int(occ.time_step), sh.from_commonroad(occ.shape)))
    occupancies.sort(key=lambda o: o.time_step)
    return DynamicObstacle(
        id=int(obs.obstacle_id),
        obstacle_type=_enum_name(obs.obstacle_type),
        shape=sh.from_commonroad(obs.obstacle_shape),
        prediction=kind,
        occupancies=tuple(occupancies),
    )


# --------------------------------------------------------------------------- ego
def _get(state, name: str, default: float = 0.0) -> float:
    if state.has_value(name):
        value = getattr(state, name)
        if value is not None and not isinstance(value, (CrInterval,)):
            return float(value)
    return default


def convert_initial_state(pp: PlanningProblem) -> VehicleState:
    s = pp.initial_state
    pos = np.asarray(s.position, dtype=float)
    return VehicleState(
        time_step=int(s.time_step),
        position=(float(pos[0]), float(pos[1])),
        orientation=_get(s, "orientation"),
        velocity=_get(s, "velocity"),
        yaw_rate=_get(s, "yaw_rate"),
        slip_angle=_get(s, "slip_angle"),
        acceleration=_get(s, "acceleration"),
    )


def vehicle_parameters(vehicle_id: int = DEFAULT_VEHICLE_ID) -> VehicleParameters:
    """Official parameters from commonroad-vehicle-models."""
    from ..dynamics.params import official_parameters

    p = official_parameters(vehicle_id)
    return VehicleParameters(
        vehicle_type=VEHICLE_TYPES[vehicle_id],
        vehicle_id=vehicle_id,
        length=float(p.l),
        width=float(p.w),
        a=float(p.a),
        b=float(p.b),
        steering_min=float(p.steering.min),
        steering_max=float(p.steering.max),
        steering_rate_min=float(p.steering.v_min),
        steering_rate_max=float(p.steering.v_max),
        v_min=float(p.longitudinal.v_min),
        v_max=float(p.longitudinal.v_max),
        v_switch=float(p.longitudinal.v_switch),
        a_max=float(p.longitudinal.a_max),
    )


# -------------------------------------------------------------------------- goal
def _interval(value, angle: bool = False):
    if value is None:
        return None
    if isinstance(value, (CrInterval, CrAngleInterval)):
        start, end = float(value.start), float(value.end)
    else:  # an exact value
        start = end = float(value)
    return AngleInterval(start, end) if angle else Interval(start, end)


def convert_goal(pp: PlanningProblem) -> Goal:
    lanelets_of = pp.goal.lanelets_of_goal_position or {}
    states = []
    for i, gs in enumerate(pp.goal.state_list):
        ts = gs.time_step
        if isinstance(ts, CrInterval):
            t_int = Interval(int(ts.start), int(ts.end))
        else:
            t_int = Interval(int(ts), int(ts))
        position = sh.from_commonroad(gs.position) if gs.has_value("position") else None
        states.append(
            GoalState(
                time_step=t_int,
                position=position,
                goal_lanelets=tuple(int(x) for x in lanelets_of[i]) if i in lanelets_of else None,
                velocity=_interval(gs.velocity) if gs.has_value("velocity") else None,
                orientation=_interval(gs.orientation, angle=True) if gs.has_value("orientation") else None,
            )
        )
    return Goal(tuple(states))


def summarize_problem(pp: PlanningProblem) -> PlanningProblemSummary:
    goal = convert_goal(pp)
    pos = np.asarray(pp.initial_state.position, dtype=float)
    return PlanningProblemSummary(
        id=int(pp.planning_problem_id),
        initial_time_step=int(pp.initial_state.time_step),
        initial_position=(float(pos[0]), float(pos[1])),
        goal_time_steps=tuple((int(g.time_step.start), int(g.time_step.end)) for g in goal.states),
    )
