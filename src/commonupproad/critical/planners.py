"""Planners under test: callables ``plan(scenario, planning_problem) -> Trajectory`` (commonroad-io objects).

``receding`` is this project's receding-horizon safe planner; ``reactive`` is
commonroad-reactive-planner (the ``bench`` extra) in its default configuration
and its own replanning loop.  Both return a KS trajectory of a BMW 320i
(CommonRoad vehicle type 2) whose first state is the planning problem's initial
state, or raise when they find none.  :func:`load_planner` resolves
``module:function``.
"""
from __future__ import annotations

import copy
import importlib
import logging
import time
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import Error, InputError

#: the vehicle type every solution of a planner under test is checked as (CommonRoad's BMW 320i)
VEHICLE_TYPE_ID = 2


class NoTrajectory(Error):
    """The planner under test found no trajectory."""


def load_planner(spec: str) -> Callable:
    """The callable named by ``module:function``, or InputError."""
    if spec.count(":") != 1 or not all(spec.split(":")):
        raise InputError(f"--planner takes module:function (got {spec!r})")
    mod_name, fn_name = spec.split(":")
    try:
        mod = importlib.import_module(mod_name)
    except ImportError as exc:
        raise InputError(f"--planner {spec}: cannot import {mod_name} ({exc})") from None
    fn = getattr(mod, fn_name, None)
    if not callable(fn):
        raise InputError(f"--planner {spec}: {mod_name} has no callable {fn_name}")
    return fn


def _task_of(scenario, planning_problem):
    from commonroad.planning.planning_problem import PlanningProblemSet

    from ..scenario.loader import task_from_commonroad

    return task_from_commonroad(scenario, PlanningProblemSet([planning_problem]), Path(f"{scenario.scenario_id}.xml"),
                                planning_problem.planning_problem_id, vehicle_id=VEHICLE_TYPE_ID)


def receding(scenario, planning_problem):
    """This project's receding-horizon planner (default options, route guidance; the follower rule for vehicles
    from behind where the strict rule reaches no goal)."""
    from commonroad.scenario.trajectory import Trajectory

    from ..commonroad.files import ks_states
    from ..engine.receding import RecedingOptions, plan_receding
    from ..scenario.route import plan_route

    task = _task_of(scenario, planning_problem)
    try:
        route = plan_route(scenario, planning_problem, task)
    except Exception:  # noqa: BLE001 - the route is guidance only
        route = None
    # vehicles from behind count (strict); where that finds no plan to the goal, the follower rule is tried:
    # either way the trajectory is only what valid_solution then judges (every obstacle counts there)
    for rule in ("strict", "follower"):
        plan = plan_receding(task, route=route, ropts=RecedingOptions(rear_end=rule))
        if plan.goal_time_step is not None and plan.committed_steps > 0:
            break
    else:
        raise NoTrajectory(f"{plan.verdict}: " + "; ".join(plan.notes[-1:]))
    traj = plan.trajectory(task)
    return Trajectory(int(traj.time_steps[0]), ks_states(traj))


def reactive(scenario, planning_problem, max_steps: int = 400, time_limit: float = 30.0):
    """commonroad-reactive-planner's own replanning loop in its default configuration; ``time_limit`` counts the
    CPU seconds of this process (it plans in one process), so a loaded machine gives it the same budget."""
    try:
        from .._route_planner import planners

        RoutePlanner, ReferencePathPlanner = planners()  # its picture module only if it draws one
        from commonroad_rp.reactive_planner import ReactivePlanner
        from commonroad_rp.utility.config import ReactivePlannerConfiguration
        from commonroad_rp.utility.evaluation import create_full_solution_trajectory
        from commonroad_rp.utility.utils_coordinate_system import create_coordinate_system
    except ImportError as exc:
        raise InputError(f"commonroad-reactive-planner is not installed ({exc.name}); pip install -e '.[bench]'") \
            from None
    logging.getLogger("RP_LOGGER").setLevel(logging.ERROR)
    t = time.process_time()
    config = ReactivePlannerConfiguration()
    pp = planning_problem
    config.update(scenario=scenario, planning_problem=pp)
    # its kinematic check in one process: the same check, without forking a pool of 6 workers per plan() call
    # (on a machine with few cores the pool made every call several times slower)
    config.debug.multiproc = False
    if abs(config.planning.dt - scenario.dt) > 1e-12:  # its time step is the scenario's (default 0.1 s)
        config.planning.dt = float(scenario.dt)
        config.planning.planning_horizon = config.planning.dt * config.planning.time_steps_computation
    routes = RoutePlanner(scenario.lanelet_network, pp, logging_level=logging.ERROR).plan_routes()
    ref = ReferencePathPlanner(scenario.lanelet_network, pp, routes,
                               logging_level=logging.ERROR).plan_shortest_reference_path().reference_path
    planner = ReactivePlanner(config)
    reach = config.planning.planning_horizon * max(pp.initial_state.velocity, 20.0) + 10.0
    planner.set_reference_path(coordinate_system=create_coordinate_system(_extended(np.asarray(ref, float), reach)))
    goal_v = [s.velocity for s in pp.goal.state_list if s.has_value("velocity")]
    desired = (goal_v[0].start + goal_v[0].end) / 2 if goal_v else pp.initial_state.velocity
    freq = config.planning.replanning_frequency
    # the recorded trajectory starts with the initial state (its own run_planner.py records it first): without
    # it the solution would start one time step late
    planner.record_state_and_input(planner.x_0)
    optimal, idx, steps = None, 0, 0
    while not planner.goal_reached() and steps < max_steps:
        if time.process_time() - t > time_limit:
            raise NoTrajectory(f"stopped by the time limit of {time_limit:g} CPU seconds at time step "
                               f"{planner.x_0.time_step}")
        if steps % freq == 0:
            planner.set_desired_velocity(desired_velocity=desired, current_speed=planner.x_0.velocity)
            optimal = planner.plan()
            if not optimal:
                reasons = ", ".join(f"{k} {v}" for k, v in planner.infeasible_reason_dict.items() if v)
                raise NoTrajectory(f"no feasible collision-free trajectory sampled at time step "
                                   f"{planner.x_0.time_step} (of {planner.total_count_samples} samples: "
                                   f"{planner.infeasible_count_kinematics} kinematically infeasible"
                                   f"{' (' + reasons + ')' if reasons else ''}, "
                                   f"{planner.infeasible_count_collision} in collision)")
            idx = 1
        else:
            idx += 1
        planner.record_state_and_input(optimal[0].state_list[idx])
        planner.reset(initial_state_cart=planner.record_state_list[-1],
                      initial_state_curv=(optimal[1][idx], optimal[2][idx]),
                      collision_checker=planner.collision_checker, coordinate_system=planner.coordinate_system)
        steps += 1
    if not planner.goal_reached():
        raise NoTrajectory(f"goal not reached within {max_steps} steps")
    traj = create_full_solution_trajectory(config, copy.deepcopy(planner.record_state_list))
    first, init = traj.state_list[0], pp.initial_state
    for attr in init.attributes:  # its first state is the initial state (the rear-axle round trip drifts)
        if hasattr(first, attr):
            setattr(first, attr, copy.deepcopy(getattr(init, attr)))
    return traj


def _extended(path: np.ndarray, length: float) -> np.ndarray:
    """``path`` continued straight by ``length`` m at both ends (points 1 m apart): the reactive planner's
    samples over its planning horizon run past the reference path's end near the goal, and a coordinate outside
    the curvilinear projection domain is an exception in its kinematic check."""
    steps = np.arange(1.0, length + 1.0)[:, None]
    head = path[0] - steps[::-1] * _unit(path[1] - path[0])
    tail = path[-1] + steps * _unit(path[-1] - path[-2])
    return np.vstack([head, path, tail])


def _unit(d: np.ndarray) -> np.ndarray:
    return d / max(float(np.hypot(*d)), 1e-9)


def solution_of(scenario, planning_problem, trajectory):
    """A CommonRoad Solution: ``trajectory`` as a KS trajectory of the BMW 320i."""
    from commonroad.common.solution import CostFunction, PlanningProblemSolution, Solution, VehicleModel, VehicleType

    pps = PlanningProblemSolution(planning_problem_id=planning_problem.planning_problem_id,
                                  vehicle_type=VehicleType(VEHICLE_TYPE_ID), vehicle_model=VehicleModel.KS,
                                  cost_function=CostFunction.WX1, trajectory=trajectory)
    return Solution(scenario.scenario_id, [pps])


def trajectory_xy(trajectory) -> np.ndarray:
    return np.array([s.position for s in trajectory.state_list], dtype=float)
