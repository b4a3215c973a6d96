"""The one place where the batch meets the ``plan`` job: settings -> plan options, and a plan's report ->
the batch's flat record.  Everything else in the package only sees :class:`Settings` and dicts."""
from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Optional

from ..errors import InputError
from .tasks import Settings

#: the plan's phases, as they appear in PlanReport.seconds (fixed columns of results.csv, in this order)
PHASES = ("load", "single", "route", "receding", "synthesis", "search", "write", "validation", "gif", "plots",
          "export", "queries", "total")
#: the drivability checker's checks (ValidationReport.to_dict keys) -> results.csv columns
CHECKS = (("collision", "check_collision"), ("road compliance", "check_road"),
          ("kinematic feasibility", "check_feasibility"), ("goal reached", "check_goal"),
          ("continuous collision", "check_continuous_collision"))


def plan_options(s: Settings):
    """(game options, limits, receding options) for one grid point, exactly as ``commonupproad plan`` builds
    them from the same command-line options."""
    from ..cli import _inputs
    from ..engine.explore import Limits
    from ..game.options import preset as make_preset

    base = make_preset(s.preset)
    inputs = _inputs(base.dynamics, s.accelerations, s.yaw_rates, s.steering_rates, base.inputs)
    options = base.with_(horizon=s.horizon, period_steps=s.period_steps, safety_margin=s.margin,
                         collision=s.collision, opponents=s.opponents, inputs=inputs,
                         action_names=() if inputs is not None else None).validate()
    from ..planning import plan_options as plan_game_options

    options, receding = plan_game_options(options, s.time, stage_horizon=s.stage_horizon or None,
                                          commit_steps=s.commit_steps or None, brake=s.brake,
                                          time_limit=s.time_limit, rear_end=s.rear_end)
    limits = Limits(max_states=s.state_budget, time_limit=s.time_limit, progress=False)
    return options, limits, receding


def plan_one(scenario: Path, planning_problem: Optional[int], s: Settings, out: Path,
             queries: Optional[str] = None, gif: bool = False, plots: bool = False) -> dict:
    """Plan one task into ``out`` and return its record (JSON-ready; see :func:`record_from_report`)."""
    from ..planning import run_plan

    options, limits, receding = plan_options(s)
    limits = dataclasses.replace(limits, deadline=time.perf_counter() + s.time_limit)  # the task's whole plan
    report = run_plan(scenario, out, planning_problem, options, limits, gif=gif,
                      validate=s.validate, plots=plots, planner=s.planner, receding=receding,
                      overwrite=True)  # a retried or resumed task replaces its own earlier files
    record = record_from_report(report)
    if queries:
        t0 = time.perf_counter()
        record["queries"] = run_queries(scenario, report.planning_problem_id, options, s, queries)
        record["seconds"]["queries"] = round(time.perf_counter() - t0, 3)
    return record


def record_from_report(report) -> dict:
    """The batch's view of a PlanReport: verdict, validity per check, times per phase, states, memory."""
    v = report.validation or {}
    stats = report.search or {}
    states = stats.get("states", stats.get("states_expanded"))
    rec = {
        "scenario_id": report.scenario_id,
        "planning_problem": report.planning_problem_id,
        "verdict": str(report.verdict),
        "assumption": getattr(report, "assumption", None),
        "safe": report.safe,
        "goal_reached": report.goal_reached,
        "goal_time_step": report.goal_time_step,
        "plan_engine": report.engine,
        "exit_code": report.exit_code,
        "valid": v.get("valid") if v else None,
        "checks": {col: _check_verdict(v, name) for name, col in CHECKS} if v else {},
        "road_boundary_method": v.get("road_boundary_method") if v else None,
        "limited_by": limited_by(report),
        "states": states,
        "engine_peak_memory_mb": stats.get("peak_memory_mb"),
        "seconds": dict(report.seconds),
        "actions": list(report.actions),
        "notes": list(report.notes),
        "report": report.to_dict(),
    }
    return rec


#: wall-clock and memory limits, whose effect depends on the machine's speed and load
MACHINE_LIMITS = ("time limit", "retry time", "memory budget")


def limited_by(report) -> str:
    """Which limits of the machine decided this plan, ``;``-separated: the planner's ``time limit`` (or
    ``memory budget``) stopped it, the receding planner's ``retry time`` or time limit cut its retries short,
    or a drivability check hit its ``checker time limit``.  Empty when none did: the row then depends only
    on the task (the engine is deterministic), whatever the executor, the number of workers or the load."""
    stats = report.search or {}
    found = []
    for key in ("limited_by", "stopped_by"):
        if stats.get(key) in MACHINE_LIMITS and stats[key] not in found:
            found.append(stats[key])
    for c in (report.validation or {}).get("checks", ()):
        if c.get("verdict") == "error" and "did not finish within" in (c.get("detail") or ""):
            found.append("checker time limit")
            break
    return ";".join(found)


def _check_verdict(v: dict, name: str) -> str:
    for c in v.get("checks", ()):
        if c["name"] == name:
            return c["verdict"]
    return "skipped"


def run_queries(scenario: Path, planning_problem: int, options, s: Settings, text: str) -> list[dict]:
    """The query file's queries on the task's game (the embedded engine), one dict per query."""
    from ..engine.explore import Limits
    from ..game.options import GameOptions
    from ..game.timed_game import TimedGame
    from ..query import Model
    from ..uppaal.lang.query import parse_query_file
    from ..scenario.loader import load_task

    if not isinstance(options, GameOptions):
        raise InputError("--queries needs the synthesis engine")
    game = TimedGame(load_task(scenario, planning_problem), options)
    model = Model(game, Limits(max_states=s.state_budget, time_limit=s.time_limit, progress=False), seed=0)
    out = []
    for q in parse_query_file(text).queries:
        r = model.run(q)
        out.append({"query": r.query, "verdict": r.verdict, "value": r.value, "states": r.states})
    return out


def warm_up(s: Settings, directory: Path) -> None:
    """Import and compile what a task with settings ``s`` runs, on the project's demo scenario, so that every
    task forked from this process starts warm.  Best effort: a failure here is not the task's."""
    from ..scenario.demos import DEMOS

    path = DEMOS["overtake"].write(directory)
    warm = Settings(**{**s.to_dict(), "horizon": 2, "validate": False, "time_limit": 60.0})
    try:
        plan_one(path, None, warm, directory / "plan")
    except InputError:
        pass
    if s.validate:
        import commonroad_dc.feasibility.solution_checker  # noqa: F401
