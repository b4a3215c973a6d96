"""Independent validation of a plan by CommonRoad's drivability checker.

Four checks, each with its own verdict: collision with obstacles, road
compliance (road boundary), kinematic feasibility of the KS trajectory
(``trajectory_feasibility``) and goal reached.  The road boundary uses the
checker's triangulation when the optional ``triangle`` package is installed
(the ``validate`` extra, as ``valid_solution`` does) and its
``obb_rectangles`` boundary otherwise; the report says which.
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

    def to_dict(self) -> dict:
        return {"valid": self.valid, "road_boundary_method": self.road_boundary_method,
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


def validate(scenario: Scenario, problems: PlanningProblemSet, solution: Solution) -> ValidationReport:
    """Run the drivability checker on ``solution`` (``scenario`` must not contain the ego)."""
    from commonroad_dc.feasibility import solution_checker as sc

    method = "triangulation" if triangle_available() else "obb_rectangles"
    checks = [
        _run("collision", lambda: sc.obstacle_collision(scenario, problems, solution) is False),
        _run("road compliance", lambda: _road_ok(scenario, problems, solution, method)),
        _run("kinematic feasibility", lambda: _feasible(scenario, problems, solution)),
        _run("goal reached", lambda: sc.goal_reached(scenario, problems, solution) is True),
    ]
    return ValidationReport(tuple(checks), method)


def _run(name: str, fn) -> Check:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ok = bool(fn())
    except Exception as exc:  # the checker signals failures by exceptions
        kind = type(exc).__name__
        failure = kind in ("CollisionException", "GoalNotReachedException", "SolutionCheckerException",
                           "FeasibilityException")
        message = str(exc).strip().splitlines()[0] if str(exc).strip() else kind
        return Check(name, FAIL if failure else ERROR, f"{kind}: {message}")
    return Check(name, PASS if ok else FAIL)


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
