"""One planner interface: ``Planner.plan(task) -> PlanResult``.

* :class:`SingleHorizonPlanner` -- one exhaustive horizon: explore, ``control: A[] safe``, the DP-optimal run
  under the permissive strategy (:mod:`.single_horizon`);
* :class:`RecedingPlanner` -- chained horizon-bounded safe strategies with fail-safe terminal states
  (:mod:`.receding`), on the KS model with replayed obstacles;
* :class:`AutoPlanner` -- the receding planner when the goal lies beyond one horizon, else one horizon first
  and the receding planner when that does not reach the goal.

Every planner honours its :class:`~.explore.Limits` (states, seconds, memory; Ctrl-C) with an ``inconclusive``
verdict, and returns the trajectory already converted to scenario time steps.
"""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Optional, Protocol

import numpy as np

from ..game.options import GameOptions, preset
from ..game.timed_game import TimedGame
from ..scenario.task import PlanningTask
from .explore import Limits
from .verdict import GOAL_REACHED, NO_SAFE_PLAN, PLAN_INCONCLUSIVE, Verdict

#: names of the planners (``--planner``)
PLANNERS = ("auto", "single", "receding")


@dataclass(frozen=True, eq=False)
class PlanResult:
    """What a planner found: the verdict, the trajectory (when there is one) and what it did."""

    planner: str  # "single" | "receding"
    verdict: Verdict
    trajectory: Optional[Any]  # commonroad.trajectory.EgoTrajectory
    actions: tuple[str, ...]
    horizon: int  # periods (of one stage, for the receding planner)
    period: float  # seconds
    stats: dict  # states, transitions, ... (engine statistics)
    notes: tuple[str, ...] = ()
    seconds: dict = field(default_factory=dict)  # per phase
    #: the assumption a ``safe_under_assumption`` plan rests on
    assumption: Optional[str] = None
    #: single horizon: the query verdicts (control: A[] safe, ...)
    queries: dict = field(default_factory=dict)
    #: receding: the record of stages, committed steps, fallbacks, the route
    record: dict = field(default_factory=dict)
    #: no_safe_plan: what defeats every action sequence, and what was tried
    explanation: dict = field(default_factory=dict)
    #: the game of one horizon from the initial state (what model.xml exports)
    game: Optional[TimedGame] = None
    #: single horizon: the synthesis (graph, permissive strategy) for strategy files and pictures
    synthesis: Optional[Any] = None

    @property
    def safe(self) -> bool:
        return Verdict(self.verdict).safe and self.trajectory is not None

    @property
    def goal_time_step(self) -> Optional[int]:
        return None if self.trajectory is None else self.trajectory.goal_time_step


class Planner(Protocol):
    name: str

    def plan(self, task: PlanningTask) -> PlanResult: ...


def _verdict_notes(verdict: Verdict, stats: dict) -> tuple[str, ...]:
    if verdict == PLAN_INCONCLUSIVE:
        return (f"inconclusive: stopped by {stats.get('stopped_by')} before a safe plan was found",)
    if verdict == NO_SAFE_PLAN:
        return ("no safe strategy exists: every way of playing the game leaves the road or collides",)
    return ()


class SingleHorizonPlanner:
    """One exhaustive horizon of the game from the initial state."""

    name = "single"

    def __init__(self, options: Optional[GameOptions] = None, limits: Optional[Limits] = None):
        self.options = (options or preset("default")).validate()
        self.limits = limits or Limits(progress=False)

    def plan(self, task: PlanningTask) -> PlanResult:
        from ..commonroad.trajectory import run_to_trajectory
        from .single_horizon import synthesize

        start = time.perf_counter()
        game = TimedGame(task, self.options)
        syn = synthesize(game, self.limits)
        traj = run_to_trajectory(game, syn.run) if syn.run is not None else None
        names = tuple(game.action_names[a] for a in syn.run.actions) if syn.run is not None else ()
        stats = syn.stats.to_dict()
        verdict = Verdict(syn.verdict)
        queries = {"control: A[] safe": syn.safe, "control: A<> goal under safe": syn.goal_guaranteed,
                   "E<> goal under safe": syn.goal_possible, "minE(D) under safe": syn.value}
        explanation = {}
        if verdict == NO_SAFE_PLAN:
            explanation = _single_explanation(syn)
        return PlanResult(self.name, verdict, traj, names, game.horizon, game.period, stats,
                          tuple(syn.notes) + _verdict_notes(verdict, stats),
                          {"synthesis": time.perf_counter() - start}, queries=queries, explanation=explanation,
                          game=game, synthesis=syn)


def _single_explanation(syn) -> dict:
    """Where every run of one horizon fails: the latest layer any run reaches safely, and the game's
    counterexample (:mod:`.counterexample`): the time step by which every action sequence is defeated and the
    obstacle, or the road edge, that defeats the longest-lasting ones."""
    from .counterexample import counterexample

    graph = syn.graph
    game = graph.game
    reached = max((t for t, layer in enumerate(graph.layers) if len(layer)), default=0)
    cex = counterexample(graph)
    n = len(game.action_names)
    summary = (f"no safe plan from time step {game.time_step(0)} over the {game.horizon}-period horizon "
               f"(periods of {game.period:g} s, {n} action{'s' if n != 1 else ''}; no other period or action set "
               f"was tried)")
    if cex is not None:
        summary += f": {cex.summary}"
    return {"horizon": game.horizon, "deepest_safe_layer": int(reached),
            "time_step": int(game.time_step(reached)), "summary": summary,
            "counterexample": cex.to_dict() if cex is not None else None, "period_s": float(game.period),
            "other_periods_tried": False,
            "tried": [{"planner": "single", "horizon": game.horizon, "actions": list(game.action_names)}]}


class RecedingPlanner:
    """Chained safe stages with fail-safe terminal states (:func:`.receding.plan_receding`)."""

    name = "receding"

    def __init__(self, options: Optional[GameOptions] = None, limits: Optional[Limits] = None, ropts=None,
                 route: Any = "auto", route_source: Optional[Callable[[PlanningTask], tuple]] = None):
        """``route``: a :class:`~..scenario.route.Route`, None (Euclidean guidance) or "auto" (commonroad-route-
        planner's route for the task, from ``route_source(task) -> (route, notes)`` or the task's file)."""
        from .receding import RecedingOptions

        self.options = (options or preset("default")).validate()
        self.limits = limits or Limits(progress=False)
        self.ropts = (ropts or RecedingOptions()).validate()
        self.route = route
        self.route_source = route_source

    def _route(self, task: PlanningTask):
        if self.route != "auto":
            return self.route, []
        if self.route_source is not None:
            return self.route_source(task)
        from ..scenario.route import route_for_file

        try:
            return route_for_file(task.source, task.ego.planning_problem_id, task=task), []
        except Exception as exc:  # noqa: BLE001 - the route is guidance only
            return None, [f"no route from commonroad-route-planner ({type(exc).__name__}: {exc}); "
                          "the planner uses the Euclidean distance to the goal"]

    def plan(self, task: PlanningTask) -> PlanResult:
        from .receding import plan_receding

        t_route = time.perf_counter()
        if self.route == "auto" and self.limits.until(t_route).expired():  # the planner stops at once anyway
            route, route_notes = None, ["no route planned: the time limit had passed"]
        else:  # (commonroad-route-planner is not interruptible: it may overrun the time limit by its duration)
            route, route_notes = self._route(task)
        seconds = {"route": time.perf_counter() - t_route}
        t_plan = time.perf_counter()
        limits = dataclasses.replace(self.limits, time_limit=max(self.limits.time_limit - seconds["route"], 0.01))
        rplan = plan_receding(task, self.options, route, self.ropts, limits)
        seconds["receding"] = time.perf_counter() - t_plan
        ropts = rplan.options
        traj = rplan.trajectory(task) if rplan.has_trajectory else None
        stats = {"states": sum(st.states for st in rplan.stages), "stages": len(rplan.stages),
                 "seconds": {"receding": round(rplan.seconds, 4)}, "stopped_by": rplan.stopped_by,
                 "limited_by": rplan.limited_by}
        record = {"horizon": ropts.horizon, "commit": ropts.commit, "brake": rplan.brake,
                  "rear_end": ropts.rear_end, "committed_steps": rplan.committed_steps,
                  "fallbacks": rplan.fallbacks, "seconds": round(rplan.seconds, 3),
                  "route": None if route is None else {"lanelets": list(route.lanelet_ids),
                                                       "length_m": round(route.length, 2), "goal_s": route.goal_s},
                  "stages": [st.to_dict() for st in rplan.stages]}
        game = TimedGame(task, self.options)
        verdict = Verdict(rplan.verdict)
        notes = tuple(route_notes) + tuple(rplan.notes) + _verdict_notes(verdict, stats)
        return PlanResult(self.name, verdict, traj, tuple(a for st in rplan.stages for a in st.actions),
                          ropts.horizon, game.period, stats, notes, seconds,
                          assumption=rplan.assumption, record=record,
                          explanation=dict(rplan.explanation), game=game)


def receding_applies(options: GameOptions) -> bool:
    """Whether the receding planner can plan with these game options (KS model, replayed obstacles)."""
    return options.dynamics == "ks" and options.opponents == "replay"


class AutoPlanner:
    """The receding planner when the goal lies beyond one horizon; else one horizon first, and the receding planner
    when that does not reach the goal; one horizon only when the options do not suit the receding planner."""

    name = "auto"

    def __init__(self, options: Optional[GameOptions] = None, limits: Optional[Limits] = None, ropts=None,
                 route: Any = "auto", route_source: Optional[Callable[[PlanningTask], tuple]] = None):
        self.options = (options or preset("default")).validate()
        self.limits = limits or Limits(progress=False)
        self.single = SingleHorizonPlanner(self.options, self.limits)
        self.receding = RecedingPlanner(self.options, self.limits, ropts, route, route_source)

    def plan(self, task: PlanningTask) -> PlanResult:
        if not receding_applies(self.options):
            return self.single.plan(task)
        if goal_beyond_horizon(TimedGame(task, self.options)):
            return self.receding.plan(task)
        start = time.perf_counter()
        single = self.single.plan(task)
        if single.verdict == GOAL_REACHED or single.verdict == PLAN_INCONCLUSIVE and \
                single.stats.get("stopped_by") == "interrupt":
            return single
        spent = time.perf_counter() - start
        left = dataclasses.replace(self.limits, time_limit=max(self.limits.time_limit - spent, 0.01),
                                   max_states=max(int(self.limits.max_states) - int(single.stats.get("states", 0)), 1))
        receding = RecedingPlanner(self.options, left, self.receding.ropts, self.receding.route,
                                   self.receding.route_source).plan(task)
        note = (f"one horizon ({single.verdict}) did not reach the goal: the receding-horizon planner was used",)
        stats = receding.stats
        if single.stats.get("stopped_by") in ("time limit", "memory budget") and not stats.get("limited_by"):
            stats = {**stats, "limited_by": single.stats["stopped_by"]}  # the one horizon's limit handed over
        return dataclasses.replace(receding, notes=note + receding.notes, stats=stats,
                                   seconds={"single": round(spent, 4), **receding.seconds})


def make_planner(name: str, options: Optional[GameOptions] = None, limits: Optional[Limits] = None, ropts=None,
                 route: Any = "auto", route_source=None) -> Planner:
    """The planner called ``name`` (:data:`PLANNERS`)."""
    from ..errors import InputError

    if name == "single":
        return SingleHorizonPlanner(options, limits)
    if name == "receding":
        return RecedingPlanner(options, limits, ropts, route, route_source)
    if name == "auto":
        return AutoPlanner(options, limits, ropts, route, route_source)
    raise InputError(f"unknown planner {name!r} (known: {', '.join(PLANNERS)})")


def goal_beyond_horizon(game: TimedGame) -> bool:
    """Whether one horizon cannot reach the goal: its first time step lies beyond it, or its area lies
    farther than the fastest action sequence can drive in it."""
    ti = game.task.goal.time_interval
    if ti.start > game.time_step(game.horizon):
        return True
    area = game.task.goal.position_area
    if area is None:
        return False
    import shapely

    s0 = game.task.ego.initial_state
    t = game.horizon * game.period
    a_up = max(float(np.max(np.asarray(game.options.inputs)[:, 1])), 0.0) if game.dynamics.kind == "ks" else 0.0
    reach = s0.velocity * t + 0.5 * a_up * t * t
    return float(shapely.distance(shapely.Point(s0.position), area)) > reach


__all__ = ["AutoPlanner", "PLANNERS", "PlanResult", "Planner", "RecedingPlanner", "SingleHorizonPlanner",
           "goal_beyond_horizon", "make_planner", "receding_applies"]
