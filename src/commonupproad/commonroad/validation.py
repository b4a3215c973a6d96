"""Independent validation of a plan by CommonRoad's drivability checker.

Five checks, each with its own verdict: collision with obstacles at the time
steps, continuous collision with obstacles (the checker's swept volumes:
``trajectory_preprocess_obb_sum`` of the ego's and every dynamic obstacle's
time-variant collision object, so every pair of consecutive occupancies
becomes one OBB enclosing both), road compliance (road boundary), kinematic
feasibility of the KS trajectory (``trajectory_feasibility``) and goal
reached, each in its own forked process, all at once (the feasibility check in
one part per CPU: it checks every transition of the trajectory on its own, so
each part holds consecutive transitions). :class:`PreparedValidation` loads the
checker in a forked process beforehand (while the plan is found); made without
a scenario (``plan`` makes it when the command starts, so the checker's imports
run beside the command's own), it reads the scenario file itself once
:meth:`PreparedValidation.load_scenario` names it. This module imports
commonroad-io and the checker only inside its functions.  The road
boundary is by default the checker's triangulation
(what ``valid_solution`` uses; it needs the ``triangle`` package), falling back
to its ``obb_rectangles`` boundary (more conservative at junctions) without
``triangle``.  The report says which was used.

On a map whose lane adjacency the checker's boundary construction walks in a
circle (``lanelet_bounds.lane_sections`` never terminates, e.g. ZAM_Tutorial:
lanelet 2's right neighbour 1 has 2 as its left neighbour, both "opposite
direction"), the road check is reported as ``error`` at once, naming the
lanelets, instead of waiting for the time limit.
"""
from __future__ import annotations

import warnings
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Optional

from ..errors import ArgumentError

if TYPE_CHECKING:
    from commonroad.common.solution import Solution
    from commonroad.planning.planning_problem import PlanningProblemSet
    from commonroad.scenario.scenario import Scenario

PASS, FAIL, ERROR = "pass", "fail", "error"
#: the name of the drivability checker's continuous (OBB-sum swept volume) collision check
CONTINUOUS = "continuous collision"


@dataclass(frozen=True)
class Check:
    name: str
    verdict: str
    detail: str = ""


@dataclass(frozen=True)
class ValidationReport:
    checks: tuple[Check, ...]
    road_boundary_method: str

    @property
    def valid(self) -> bool:
        """What ``valid_solution`` decides: every check but the continuous one (an extra, conservative check)."""
        return all(c.verdict == PASS for c in self.checks if c.name != CONTINUOUS)

    def passed(self, name: str) -> bool:
        return any(c.name == name and c.verdict == PASS for c in self.checks)

    def to_dict(self) -> dict:
        return {"valid": self.valid,
                "collision_free": self.passed("collision"),
                "road_compliant": self.passed("road compliance"),
                "feasible": self.passed("kinematic feasibility"),
                "goal_reached": self.passed("goal reached"),
                "continuous_collision_free": self.passed(CONTINUOUS),
                "road_boundary_method": self.road_boundary_method,
                "checks": [asdict(c) for c in self.checks]}

    def to_text(self) -> str:
        lines = [f"validation ({'valid' if self.valid else 'not valid'}; road boundary by {self.road_boundary_method})"]
        for c in self.checks:
            lines.append(f"  {c.name:22s} {c.verdict}" + (f"  {c.detail}" if c.detail else ""))
        return "\n".join(lines)


def triangle_available() -> bool:
    try:
        import triangle  # noqa: F401
    except ImportError:
        return False
    return True


def validate(scenario: Scenario, problems: PlanningProblemSet, solution: Solution,
             road_boundary: str = "auto", time_limit: float = 60.0, exclude_ids=frozenset()) -> ValidationReport:
    """Run the drivability checker on ``solution`` (see :func:`start_validation`) and wait for its verdicts."""
    return start_validation(scenario, problems, solution, road_boundary, time_limit, exclude_ids).result()


class PendingValidation:
    """The drivability checker's checks running in forked processes; :meth:`result` waits for them."""

    def __init__(self, collect):
        self._collect = collect
        self._report: Optional[ValidationReport] = None

    def result(self) -> ValidationReport:
        if self._report is None:
            self._report = self._collect()
        return self._report


def start_validation(scenario: Scenario, problems: PlanningProblemSet, solution: Solution,
                     road_boundary: str = "auto", time_limit: float = 60.0,
                     exclude_ids=frozenset()) -> PendingValidation:
    """Start the drivability checker on ``solution`` and return at once: the caller may do other work (draw
    the pictures) while the checks run; ``.result()`` gives the report.

    ``scenario`` must not contain the ego, or name it in ``exclude_ids``: those obstacles are removed in the
    checks' forked processes, never in ``scenario``.

    ``road_boundary`` is ``auto`` (``triangulation`` when ``triangle`` is installed, else
    ``obb_rectangles``), ``triangulation`` (what ``valid_solution`` uses) or ``obb_rectangles`` (the
    checker's rectangle boundary: no extra dependency, more conservative at junctions).  The four checks
    run at once (the continuous collision check too), each in a forked process, and give the verdict ``error`` after ``time_limit`` seconds.
    """
    from commonroad_dc.feasibility import solution_checker as sc

    if road_boundary not in ("auto", "triangulation", "obb_rectangles"):
        raise ArgumentError(f"unknown road boundary method {road_boundary!r}")
    method = "triangulation" if road_boundary in ("auto", "triangulation") and triangle_available() \
        else "obb_rectangles"
    loop = boundary_construction_loops(scenario.lanelet_network)
    # the feasibility check reconstructs the inputs of every transition on its own: its parts run at once
    feasible = [(lambda part=part: _feasible(scenario, problems, part)) for part in _feasibility_parts(solution)]
    jobs = [("collision", [lambda: sc.obstacle_collision(scenario, problems, solution) is False]),
            (CONTINUOUS, [lambda: _continuous_collision_ok(scenario, problems, solution)]),
            ("road compliance", [lambda: _road_ok(scenario, problems, solution, method)]),
            ("kinematic feasibility", feasible),
            ("goal reached", [lambda: sc.goal_reached(scenario, problems, solution) is True])]
    started = {}
    for name, fns in jobs:
        if name == "road compliance" and loop is not None:
            continue
        started[name] = [_start_child(_without(scenario, exclude_ids, fn)) for fn in fns]
    import time

    deadline = time.monotonic() + time_limit

    def collect() -> ValidationReport:
        checks = []
        for name, _ in jobs:
            if name not in started:
                a, b = loop
                checks.append(Check(name, ERROR, f"the drivability checker's road-boundary construction does not "
                                                 f"terminate on this map (its lane-section walk circles between "
                                                 f"lanelets {a} and {b}: inconsistent adjacency)"))
                continue
            parts = [_verdict(name, lambda child=child: _collect(*child, max(deadline - time.monotonic(), 0.01)),
                              time_limit) for child in started[name]]
            checks.append(next((c for c in parts if c.verdict != PASS), parts[0]))  # every part must pass
        return ValidationReport(tuple(checks), method)

    return PendingValidation(collect)


class PreparedValidation:
    """The drivability checker loaded in a forked process while the caller does other work (finds the plan):
    :meth:`start` hands it the solution and returns a :class:`PendingValidation` at once, whose checks
    (:func:`start_validation`'s, forked from that process) do not pay the checker's import again.

    ``scenario`` and ``problems`` are those of the moment this object is made (the process is a fork): obstacles
    added to ``scenario`` later are not seen by the checks.  Made with ``scenario=None``, the process loads the
    checker at once and reads the scenario file :meth:`load_scenario` names (the file the caller's ``scenario``
    was read from, so both are the same).  Should the process be gone, :meth:`start` runs
    :func:`start_validation` here instead.  :meth:`close` ends an unused process."""

    def __init__(self, scenario: "Optional[Scenario]" = None, problems: "Optional[PlanningProblemSet]" = None,
                 road_boundary: str = "auto", time_limit: float = 60.0):
        import multiprocessing as mp

        if road_boundary not in ("auto", "triangulation", "obb_rectangles"):
            raise ArgumentError(f"unknown road boundary method {road_boundary!r}")
        self._scenario, self._problems = scenario, problems
        self._road_boundary, self._time_limit = road_boundary, time_limit
        self._busy = False  # a solution was handed over: the process may have forked the checks
        ctx = mp.get_context("fork")
        self._conn, child = ctx.Pipe()
        # not a daemon: it forks the checks (its end is :meth:`close` or the pipe's, not the interpreter's exit)
        self._proc = ctx.Process(target=_serve, args=(child, self._conn, scenario, problems, road_boundary,
                                                      time_limit))
        self._proc.start()
        child.close()

    def load_scenario(self, path, scenario: "Scenario", problems: "PlanningProblemSet") -> None:
        """For one made without a scenario: the process reads ``path``, the file ``scenario`` and ``problems``
        were read from (they are kept here for checking in this process, should the other be gone)."""
        self._scenario, self._problems = scenario, problems
        try:
            self._conn.send(("scenario", str(path)))
        except (OSError, ValueError):  # the process is gone: start() checks here
            pass

    def start(self, solution: "Solution", exclude_ids=frozenset()) -> PendingValidation:
        """The checks of ``solution`` (``exclude_ids``: obstacles of the caller's scenario the checks ignore)."""
        if self._scenario is None:
            raise ArgumentError("PreparedValidation.start: load_scenario() first (made without a scenario)")
        self._busy = True
        try:
            self._conn.send(("solution", solution, frozenset(exclude_ids)))
        except (OSError, ValueError):  # the process is gone (an interrupt, the OOM killer): check here
            self.close()
            return start_validation(self._scenario, self._problems, solution, self._road_boundary,
                                    self._time_limit, exclude_ids)
        proc, conn, limit = self._proc, self._conn, self._time_limit

        def collect() -> ValidationReport:
            try:
                got = conn.recv() if conn.poll(limit + 30.0) else None
            except (EOFError, OSError):
                got = None
            proc.join(1.0)
            if proc.is_alive():
                proc.kill()
            conn.close()
            if isinstance(got, ValidationReport):
                return got
            detail = "the drivability checker's process ended without verdicts" if got is None else str(got)
            return ValidationReport(tuple(Check(name, ERROR, detail) for name in CHECK_NAMES), "unknown")

        return PendingValidation(collect)

    def close(self) -> None:
        """End the process without checking anything (idempotent)."""
        try:
            self._conn.close()
        except OSError:
            pass
        if not self._busy and self._proc.is_alive():  # still loading or waiting: nothing of it to wait for
            self._proc.kill()
        self._proc.join(0.5)
        if self._proc.is_alive():
            self._proc.kill()
            self._proc.join(1.0)


#: the checks' names, in the report's order
CHECK_NAMES = ("collision", CONTINUOUS, "road compliance", "kinematic feasibility", "goal reached")


def _serve(conn, parent_end, scenario, problems, road_boundary: str, time_limit: float) -> None:
    """The process of a :class:`PreparedValidation`: load the checker, (without ``scenario``: wait for the
    scenario file's path and read it), wait for one solution, send its report."""
    import multiprocessing as mp
    import os
    import signal

    parent_end.close()  # the caller's end: its closing (or the caller's death) ends the waits below

    def stop(signum, frame):  # Ctrl-C or the parent's end: the checks stop with this process, silently
        for child in mp.active_children():
            child.kill()
        os._exit(0)

    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            _defer_pyplot()  # the checker imports it without drawing: not in this process, unless used
            from commonroad_dc.feasibility import solution_checker  # noqa: F401  (the slow part, done early)

            triangle_available()
            job = conn.recv()
            if job[0] == "scenario":
                from .._quiet import quiet_commonroad
                from commonroad.common.file_reader import CommonRoadFileReader

                with quiet_commonroad():
                    scenario, problems = CommonRoadFileReader(job[1]).open()
                job = conn.recv()
            _, solution, exclude_ids = job
            report = start_validation(scenario, problems, solution, road_boundary, time_limit,
                                      exclude_ids).result()
        conn.send(report)
    except EOFError:  # closed without a solution
        pass
    except Exception as exc:  # noqa: BLE001 - reported to the parent as the checks' error
        try:
            conn.send(f"{type(exc).__name__}: {exc}")
        except OSError:
            pass
    finally:
        os._exit(0)  # skip the checker's noisy interpreter shutdown


class _DeferredModule(__import__("types").ModuleType):
    """A module in ``sys.modules`` until first used: an import binds it, any attribute but a dunder imports
    the real module (replacing this one) and is read from it."""

    __deferred__ = True

    def __getattr__(self, name: str):
        if name.startswith("__") and name.endswith("__"):
            raise AttributeError(name)
        import importlib
        import sys

        real = sys.modules.get(self.__name__)
        if real is None or getattr(real, "__deferred__", False):
            sys.modules.pop(self.__name__, None)
            real = importlib.import_module(self.__name__)
        return getattr(real, name)


def _defer_pyplot() -> None:
    """matplotlib.pyplot as a :class:`_DeferredModule` in the checker's process (not yet imported there): the
    drivability checker's collision module imports it at its top without using it (about 0.5 CPU-s); the
    checks draw nothing, and should anything use it, it is imported then."""
    import sys

    if "matplotlib.pyplot" not in sys.modules:
        sys.modules["matplotlib.pyplot"] = _DeferredModule("matplotlib.pyplot")


def boundary_construction_loops(lanelet_network) -> "tuple[int, int] | None":
    """Two lanelets between which ``commonroad_dc.boundary.lanelet_bounds.lane_sections`` would walk forever
    (its "go to the rightmost lanelet" and "expand left" loops follow adjacency pointers without a visited
    set), or None.  Mirrors those two loops with cycle detection."""
    for start in lanelet_network.lanelets:
        cur, direction, loop = _walk(lanelet_network, start, True, "right")  # to the rightmost lanelet
        if loop is None and cur is not None:
            cur, direction, loop = _walk(lanelet_network, cur, direction, "left")  # expanding left
        if loop is not None:
            return loop
    return None


def _walk(network, cur, direction: bool, side: str):
    """Follow the ``side`` neighbours as the checker does (flipping the side with opposite lanes); returns
    (last lanelet or None if a pointer dangles, direction, the looping pair or None)."""
    seen = set()
    other = "left" if side == "right" else "right"
    while True:
        s = side if direction else other
        nxt = getattr(cur, f"adj_{s}")
        if nxt is None:
            return cur, direction, None
        direction = direction == getattr(cur, f"adj_{s}_same_direction")
        if (nxt, direction) in seen:
            return cur, direction, (cur.lanelet_id, nxt)
        seen.add((nxt, direction))
        cur = network.find_lanelet_by_id(nxt)
        if cur is None:
            return None, direction, None


def _without(scenario, exclude_ids, fn):
    """``fn`` run after removing ``exclude_ids`` from ``scenario`` (in the forked child that runs it)."""
    if not exclude_ids:
        return fn

    def run():
        for oid in exclude_ids:
            obstacle = scenario.obstacle_by_id(oid)
            if obstacle is not None:
                scenario.remove_obstacle(obstacle)
        return fn()

    return run


def _run(name: str, fn, time_limit: float = 60.0) -> Check:
    return _verdict(name, lambda: _in_child(fn, time_limit), time_limit)


def _verdict(name: str, get, time_limit: float) -> Check:
    try:
        ok = get()
    except TimeoutError:
        return Check(name, ERROR, f"the drivability checker did not finish within {time_limit:g} s")
    except Exception as exc:  # the checker signals failures by exceptions
        kind = type(exc).__name__
        failure = kind in ("CollisionException", "GoalNotReachedException", "SolutionCheckerException",
                           "FeasibilityException")
        message = str(exc).strip().splitlines()[0] if str(exc).strip() else kind
        return Check(name, FAIL if failure else ERROR, f"{kind}: {message}")
    return Check(name, PASS if ok else FAIL)


class _ChildError(Exception):
    def __init__(self, kind: str, message: str):
        super().__init__(message)
        self.kind = kind

    def __str__(self) -> str:
        return self.args[0]


def _in_child(fn, time_limit: float) -> bool:
    """Run ``fn`` in a forked process; its result or its exception (type name and message) come back."""
    return _collect(*_start_child(fn), time_limit)


def _start_child(fn):
    """Fork a process running ``fn``; returns (process, receiving end of its pipe)."""
    import multiprocessing as mp

    ctx = mp.get_context("fork")
    parent, child = ctx.Pipe(duplex=False)

    def target():
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                child.send(("ok", bool(fn())))
        except Exception as exc:  # noqa: BLE001 - reported to the parent
            child.send(("exc", type(exc).__name__, str(exc)))
        finally:
            child.close()
            import os

            os._exit(0)  # skip the checker's noisy interpreter shutdown

    proc = ctx.Process(target=target, daemon=True)
    proc.start()
    return proc, parent


def _collect(proc, parent, time_limit: float) -> bool:
    """The result of a :func:`_start_child` child within ``time_limit`` s (TimeoutError, or its exception)."""
    got = parent.recv() if parent.poll(time_limit) else None
    proc.join(1.0)
    if proc.is_alive():
        proc.kill()
    if got is None:
        raise TimeoutError
    if got[0] == "ok":
        return got[1]
    err = _ChildError(got[1], got[2])
    err.__class__ = type(got[1], (_ChildError,), {})
    raise err


def _road_ok(scenario, problems, solution, method: str) -> bool:
    from commonroad_dc.feasibility import solution_checker as sc

    if method == "triangulation":
        return sc.boundary_collision(scenario, problems, solution) is False
    from commonroad_dc.boundary.boundary import create_road_boundary_obstacle
    from commonroad_dc.collision.collision_detection.pycrcc_collision_dispatch import create_collision_checker

    _, boundary = create_road_boundary_obstacle(scenario, method="obb_rectangles")
    checker = create_collision_checker(scenario.__class__(scenario.dt))
    checker.add_collision_object(boundary)
    for pps in solution.planning_problem_solutions:
        obj = sc._create_pp_solution_collision_object(problems, pps, scenario.dt)
        if checker.collide(obj):
            raise sc.CollisionException(f"the ego leaves the road boundary (obb_rectangles) in planning problem "
                                        f"solution {pps.planning_problem_id}")
    return True


def _feasibility_parts(solution, parts: Optional[int] = None) -> list:
    """``solution`` as up to ``parts`` (default: the usable CPUs, at most 4) solutions whose trajectories are
    consecutive stretches sharing their end states, so every transition of every planning problem's trajectory
    is in exactly one part.  The drivability checker's ``trajectory_feasibility`` checks each transition on its
    own (the inputs between two consecutive states), so the parts' verdicts together are the whole one's."""
    import os

    from commonroad.common.solution import PlanningProblemSolution
    from commonroad.common.solution import Solution as _Solution
    from commonroad.scenario.trajectory import Trajectory

    if parts is None:
        try:
            parts = min(4, len(os.sched_getaffinity(0)))
        except (AttributeError, OSError):
            parts = min(4, os.cpu_count() or 1)
    pps = list(solution.planning_problem_solutions)
    lengths = [len(p.trajectory.state_list) for p in pps]
    if parts <= 1 or len(pps) != 1 or lengths[0] < 2 * parts + 1:
        return [solution]
    states = pps[0].trajectory.state_list
    cuts = [round(i * (len(states) - 1) / parts) for i in range(parts + 1)]
    out = []
    for lo, hi in zip(cuts[:-1], cuts[1:]):
        p, stretch = pps[0], states[lo:hi + 1]
        part = PlanningProblemSolution(p.planning_problem_id, p.vehicle_model, p.vehicle_type, p.cost_function,
                                       Trajectory(stretch[0].time_step, stretch))
        out.append(_Solution(solution.scenario_id, [part], date=solution.date,
                             computation_time=solution.computation_time, processor_name=solution.processor_name))
    return out


def _feasible(scenario, problems, solution) -> bool:
    from commonroad_dc.feasibility import solution_checker as sc

    results = sc.solution_feasible(solution, scenario.dt, problems)
    bad = [pid for pid, (ok, _, _) in results.items() if not ok]
    if bad:
        raise sc.SolutionCheckerException(f"trajectory not kinematically feasible for the vehicle model (planning "
                                           f"problem {bad[0]})")
    return True


def _swept(tvo):
    """The checker's OBB-sum swept volumes of a time-variant collision object (one OBB per pair of steps)."""
    from commonroad_dc.collision.trajectory_queries.trajectory_queries import trajectory_preprocess_obb_sum

    out = trajectory_preprocess_obb_sum(tvo)
    return out[0] if isinstance(out, (list, tuple)) else out


def _aligned(tvo, swept, last: int):
    """The obstacle's OBB-sum volumes for the intervals that end by the ego's last time step ``last``, then its
    own occupancy at ``last``: the checker's swept volume at index i covers [i, i + 1], and an interval after the
    ego's trajectory has nothing to meet (the ego's swept object keeps its last occupancy at ``last``)."""
    import commonroad_dc.pycrcc as pycrcc

    start = swept.time_start_idx()
    if start > last - 1:
        return tvo
    out = pycrcc.TimeVariantCollisionObject(start)
    for i in range(start, min(swept.time_end_idx(), last - 1) + 1):
        out.append_obstacle(swept.obstacle_at_time(i))
    if swept.time_end_idx() >= last and tvo.time_start_idx() <= last <= tvo.time_end_idx():
        out.append_obstacle(tvo.obstacle_at_time(last))
    return out


def _continuous_collision_ok(scenario, problems, solution) -> bool:
    """The drivability checker's continuous collision check: the ego's OBB-sum swept volumes against every
    dynamic obstacle's OBB-sum swept volumes over the same intervals and the static obstacles
    (``trajectory_preprocess_obb_sum``; an obstacle whose occupancies are not rectangles is checked at its time
    steps, named in the message)."""
    import commonroad_dc.pycrcc as pycrcc
    from commonroad_dc.collision.collision_detection.pycrcc_collision_dispatch import create_collision_object
    from commonroad_dc.feasibility import solution_checker as sc

    for pps in solution.planning_problem_solutions:
        ego = sc._create_pp_solution_collision_object(problems, pps, scenario.dt)
        last = ego.time_end_idx()
        checker = pycrcc.CollisionChecker()
        unswept = []
        for obs in scenario.static_obstacles:
            checker.add_collision_object(create_collision_object(obs))
        for obs in scenario.dynamic_obstacles:
            tvo = create_collision_object(obs)
            if not isinstance(tvo, pycrcc.TimeVariantCollisionObject) or tvo.time_end_idx() <= tvo.time_start_idx():
                checker.add_collision_object(tvo)
                continue
            try:
                checker.add_collision_object(_aligned(tvo, _swept(tvo), last))
            except Exception:  # noqa: BLE001 - the OBB sum needs rectangles: keep the sampled occupancies
                checker.add_collision_object(tvo)
                unswept.append(obs.obstacle_id)
        if checker.collide(_swept(ego)):
            where = f"; obstacles {unswept} checked at their time steps only" if unswept else ""
            raise sc.CollisionException(f"the ego's swept volume (OBB sum of consecutive occupancies) meets an "
                                        f"obstacle's in planning problem solution {pps.planning_problem_id}"
                                        f"{where}")
    return True
