"""Independent validation of a plan by CommonRoad's drivability checker.

Four checks, each with its own verdict: collision with obstacles, road
compliance (road boundary), kinematic feasibility of the KS trajectory
(``trajectory_feasibility``) and goal reached.  The road boundary is the
checker's ``obb_rectangles`` boundary by default; its triangulation (what
``valid_solution`` uses; it needs the optional ``triangle`` package of the
``validate`` extra) on request, falling back to ``obb_rectangles`` without
``triangle``.  The report says which was used.
"""
from __future__ import annotations

import warnings
from dataclasses import asdict, dataclass

from commonroad.common.solution import Solution
from commonroad.planning.planning_problem import PlanningProblemSet
from commonroad.scenario.scenario import Scenario

PASS, FAIL, ERROR = "pass", "fail", "error"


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
        return all(c.verdict == PASS for c in self.checks)

    def passed(self, name: str) -> bool:
        return any(c.name == name and c.verdict == PASS for c in self.checks)

    def to_dict(self) -> dict:
        return {"valid": self.valid,
                "collision_free": self.passed("collision"),
                "road_compliant": self.passed("road compliance"),
                "feasible": self.passed("kinematic feasibility"),
                "goal_reached": self.passed("goal reached"),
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
             road_boundary: str = "obb_rectangles", time_limit: float = 60.0) -> ValidationReport:
    """Run the drivability checker on ``solution`` (``scenario`` must not contain the ego).

    ``road_boundary`` is ``obb_rectangles`` (the checker's default boundary: fast, no extra dependency) or
    ``triangulation`` (what ``valid_solution`` uses; needs ``triangle`` and can take minutes on some maps).
    Each check runs in a forked process and gives the verdict ``error`` after ``time_limit`` seconds (the
    checker's boundary construction does not finish on some maps, e.g. ZAM_Tutorial-1_2_T-1).
    """
    from commonroad_dc.feasibility import solution_checker as sc

    method = "triangulation" if road_boundary == "triangulation" and triangle_available() else "obb_rectangles"
    checks = [
        _run("collision", lambda: sc.obstacle_collision(scenario, problems, solution) is False, time_limit),
        _run("road compliance", lambda: _road_ok(scenario, problems, solution, method), time_limit),
        _run("kinematic feasibility", lambda: _feasible(scenario, problems, solution), time_limit),
        _run("goal reached", lambda: sc.goal_reached(scenario, problems, solution) is True, time_limit),
    ]
    return ValidationReport(tuple(checks), method)


def _run(name: str, fn, time_limit: float = 60.0) -> Check:
    try:
        ok = _in_child(fn, time_limit)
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


def _feasible(scenario, problems, solution) -> bool:
    from commonroad_dc.feasibility import solution_checker as sc

    results = sc.solution_feasible(solution, scenario.dt, problems)
    bad = [pid for pid, (ok, _, _) in results.items() if not ok]
    if bad:
        raise sc.SolutionCheckerException(f"trajectory not kinematically feasible for the vehicle model (planning "
                                           f"problem {bad[0]})")
    return True
