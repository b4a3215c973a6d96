"""Receding-horizon safe planning with fail-safe terminal sets, on full CommonRoad planning problems.

Each stage, from the reached state at scenario time step ``ts``:

1. explore the game over ``H`` periods (``engine.explore``);
2. mark the terminal states that are *fail-safe* (``engine.failsafe``: braking
   to a standstill stays on the road and collision-free against the known
   predictions, standing still too until their end) and solve
   ``control: A[ safe U (goal or fail-safe terminal) ]``: a state whose runs
   lead only to non-fail-safe terminals loses, exactly as a crash does;
3. pick the best action sequence under that strategy by exact DP
   (``engine.dp.layer_dp``) on a route-guided cost (:class:`GoalCost`);
4. commit ``k`` periods (all of them up to the goal if the goal is reached
   inside the horizon) and repeat.

Invariant: every committed prefix is safe and ends in a winning state, i.e. it
has a safe continuation -- the rest of the stage's plan followed by the
fail-safe manoeuvre.  If a later stage has no strategy, that continuation is
executed (the *fallback*) and planning resumes from the standstill.
"""
from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from .._signals import INTERRUPTS, is_interrupt
from ..errors import ArgumentError, InputError
from ..game.options import GameOptions, preset
from ..game.timed_game import TimedGame
from ..scenario.route import Route
from ..scenario.task import PlanningTask, VehicleState
from .deadline import Deadline, TimeLimitReached, blocks
from .dp import blocked_dp, transition_costs
from .explore import GameGraph, Limits, explore
from .failsafe import MANOEUVRES, REAR_END, FailSafe, default_brake
from .fixpoint import solve, stop_at_deadline
from .receding_cost import GoalCost
from .runs import follow

from .verdict import (FOLLOWER_ASSUMPTION, GOAL_REACHED, NO_SAFE_PLAN, PLAN_INCONCLUSIVE, SAFE_NO_GOAL,
                      SAFE_UNDER_ASSUMPTION, Verdict)

PLANNED, GOAL, FALLBACK, BRAKE = "planned", "goal", "fallback", "brake"


@dataclass(frozen=True)
class RecedingOptions:
    """Stage horizon and commitment (periods), the fail-safe and the cost weights."""

    horizon: int = 3
    commit: int = 1
    #: fail-safe deceleration (m/s^2); default: 0.8 a_max of the vehicle model (failsafe.default_brake)
    brake: Optional[float] = None
    #: fail-safe rule for replayed followers running into the ego: "strict" (every overlap counts, as in
    #: CommonRoad's checker) or "follower" (their responsibility: an assumption, verdict safe_under_assumption)
    rear_end: str = "strict"
    #: the fail-safe manoeuvre library, tried in order (see failsafe.MANOEUVRES); ("brake",): braking only
    manoeuvres: tuple[str, ...] = MANOEUVRES
    #: False: the naive ablation -- any safe terminal state is accepted (no fail-safe restriction), and a
    #: stage without a strategy ends the plan (there is no guaranteed continuation to fall back on)
    failsafe: bool = True
    #: planning stops at the goal's last time step, or this many steps after the start if earlier
    max_plan_steps: int = 2000
    time_limit: float = 120.0
    max_states_per_stage: int = 500_000
    max_fallbacks: int = 4
    #: a stage without a strategy is solved again with each of these (steering level, extra periods) in turn:
    #: steering level 1 is ``0, +-r, +-3r, +-r_max`` (see ``_steering_rates``), extra periods lengthen the
    #: stage's horizon (a goal or a fail-safe state farther ahead); () never escalates
    escalation: tuple[tuple[int, int], ...] = ((1, 0), (0, 1), (1, 1))
    #: a stage whose best run starts by braking with its hardest braking action (the stage's action set cannot
    #: keep the speed safely, e.g. into a tight curve) is explored and solved again with the richer action set
    #: (the steering rates of escalation level 1 and the midpoints between the accelerations, see
    #: ``_stage_options``); its best run is committed when it costs less.  False: never
    richer_on_brake: bool = True
    #: the first plan plays the richer stages at every such stage; False: only at stages behind the schedule
    #: (from which the route at its advisory speed needs more than ``schedule_slack`` of the time left to the
    #: goal's last time step, :func:`_behind_schedule`), and the plans after a first plan that missed the goal at
    #: every one (the first of them with the first plan's own options, when it skipped any): a plan with time to
    #: spare does not pay for them
    richer_first: bool = False
    #: the richer stages of one plan explore at most this many states together (a richer stage that would need
    #: more is given up, the default stage's run stays): a richer game grows with the cube of its actions, and on
    #: a long route with many bends its stages would dominate the plan's time (a bound on states, not seconds:
    #: the same plan on a loaded machine)
    richer_states: int = 100_000
    progress_weight: float = 1.0
    early_weight: float = 3.0
    late_weight: float = 3.0
    lateral_weight: float = 0.5
    velocity_weight: float = 1.0
    orientation_weight: float = 4.0
    #: charge per m/s above the route's advisory speed (lateral acceleration ``curve_lateral`` m/s^2 on the
    #: route's curvature, curves ahead anticipated at 3 m/s^2; see Route.advisory_speed); 0 or no route: none
    speed_weight: float = 2.0
    curve_lateral: float = 4.0
    #: speed-adaptive steering rates: per stage the KS steering rates are +-r with r the largest rate
    #: (up to the preset's) whose one-period steering change moves the lateral acceleration by at most
    #: ``lateral_step`` m/s^2 at the stage's speed; None keeps the preset's actions
    lateral_step: Optional[float] = 3.0
    #: steering rates chosen from the curvature ahead as well: with a route, the stage's rate ``r`` is at least
    #: the one that turns the current steering angle into the angle the route's curvature needs anywhere the
    #: stage can reach, within ``curve_periods`` periods (capped at the preset's rate); None: speed only
    curve_periods: Optional[float] = None
    #: an extra braking action (m/s^2) added to the preset's accelerations in every stage; None: none
    hard_brake: Optional[float] = 6.0
    #: time steps before the goal opens at which to aim to arrive, when the goal admits standing still
    #: (0: arrive on the linear schedule; 20 did not help on the shared T-junctions, see the docs)
    early_margin: int = 0
    #: the terminal state's cost counts this many periods more (a cost-to-go estimate)
    terminal_periods: float = 3.0
    #: where in the goal's time window the lateness schedule aims to reach the goal stretch's entry
    #: (0: at its first time step, 1: at its last)
    arrive_fraction: float = 1.0
    #: the "early" schedule passes this depth (m) into the goal stretch along the route at the goal's
    #: first time step (0: its entry; None: its end, i.e. arriving early and waiting inside is free)
    early_depth: Optional[float] = 0.0
    #: further guidance schedules (early_depth, arrive_fraction), each tried as a complete new plan from the
    #: initial state while no plan has reached the goal and fewer than ``retry_states`` states have been explored
    retry_schedules: tuple[tuple[Optional[float], float], ...] = ((None, 0.5), (25.0, 0.5))
    #: then, with the first schedule, complete plans whose stages are this many periods longer
    retry_horizons: tuple[int, ...] = (1,)
    #: then complete plans with these option overrides, each ((field, value), ...): by default a harder
    #: braking action (9 m/s^2) with a livelier advisory speed (8 m/s^2 lateral), for tight bends in a
    #: short goal window, then the same braking without charging an early arrival (``early_weight`` 0) at
    #: advisory speeds of 8, 6 and 4 m/s^2 lateral (how fast a tight bend can be taken depends on the line the
    #: ego drives, which the route's centre line does not know); they are tried *first* when the route at the
    #: advisory speed cannot reach the goal in its time window (``schedule_slack`` of it, ``Route.min_time``):
    #: then arriving early is not the risk, arriving late is
    retry_overrides: tuple[tuple[tuple[str, object], ...], ...] = (
        (("hard_brake", 9.0), ("curve_lateral", 8.0)),
        (("hard_brake", 9.0), ("curve_lateral", 8.0), ("early_weight", 0.0)),
        (("hard_brake", 9.0), ("curve_lateral", 6.0), ("early_weight", 0.0)),
        (("hard_brake", 9.0), ("curve_lateral", 4.0), ("early_weight", 0.0)))
    #: retries start only while fewer than this many states have been explored by every plan so far (a bound
    #: that does not depend on the machine's load; the time limit and the state budget bound them too)
    retry_states: int = 3_000_000
    #: and, if set, only while less than this many seconds have passed
    retry_time: Optional[float] = None
    #: the schedule is *tight* when the route at the advisory speed needs more than this fraction of the time
    #: to the goal's last time step
    schedule_slack: float = 0.9

    def validate(self) -> "RecedingOptions":
        if self.horizon < 1:
            raise InputError(f"stage horizon must be at least 1 period (got {self.horizon})")
        if not 1 <= self.commit <= self.horizon:
            raise InputError(f"--commit-steps must be in 1..{self.horizon} periods (got {self.commit})")
        if self.rear_end not in REAR_END:
            raise InputError(f"unknown rear-end rule {self.rear_end!r} (known: {', '.join(REAR_END)})")
        if not self.manoeuvres or self.manoeuvres[0] != "brake" or any(m not in MANOEUVRES for m in self.manoeuvres):
            raise InputError(f"fail-safe manoeuvres must start with 'brake' and be among {', '.join(MANOEUVRES)} "
                             f"(got {', '.join(self.manoeuvres) or 'none'})")
        if self.brake is not None and not self.brake > 0:
            raise InputError(f"fail-safe deceleration must be positive (got {self.brake})")
        if any(lv not in (0, 1) or not 0 <= extra <= 2 for lv, extra in self.escalation):
            raise InputError(f"escalation steps must be (steering level 0|1, extra periods 0..2) (got {self.escalation})")
        names = {f.name for f in dataclasses.fields(self)} - {"retry_schedules", "retry_horizons",
                                                               "retry_overrides", "retry_time", "retry_states"}
        for override in self.retry_overrides:
            bad = [k for k, _ in override if k not in names]
            if bad:
                raise InputError(f"retry_overrides: unknown option {bad[0]!r}")
        if any(e < 0 for e in self.retry_horizons):
            raise InputError(f"retry_horizons must be non-negative (got {self.retry_horizons})")
        if self.retry_states < 0 or (self.retry_time is not None and self.retry_time < 0):
            raise InputError("retry_states and retry_time must be non-negative")
        if self.curve_periods is not None and not self.curve_periods > 0:
            raise InputError(f"curve_periods must be positive or None (got {self.curve_periods})")
        if not 0 < self.schedule_slack <= 1:
            raise InputError(f"schedule_slack must be in (0, 1] (got {self.schedule_slack})")
        if self.richer_states < 0:
            raise InputError(f"richer_states must be non-negative (got {self.richer_states})")
        if self.max_plan_steps < 1 or self.time_limit <= 0:
            raise InputError("max_plan_steps and time_limit must be positive")
        if not 0.0 <= self.arrive_fraction <= 1.0:
            raise InputError(f"arrive_fraction must be in [0, 1] (got {self.arrive_fraction})")
        if self.early_depth is not None and self.early_depth < 0:
            raise InputError(f"early_depth must be non-negative or None (got {self.early_depth})")
        return self


@dataclass(frozen=True)
class StageRecord:
    index: int
    time_step: int  # where the stage starts
    kind: str  # planned | goal | fallback | brake
    committed_periods: int
    committed_steps: int  # scenario time steps appended to the trajectory
    actions: tuple[str, ...]
    states: int  # explored
    terminals: int
    failsafe_terminals: int
    seconds: float
    start: dict  # x, y, orientation, velocity, steering_angle
    steering_level: int = 0  # the stage's action set: 0, 1 (an escalation, RecedingOptions.escalation), 2 (RICHER)
    horizon: int = 0  # periods explored (the stage horizon, longer on escalation); 0 when nothing was explored

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclass(frozen=True, eq=False)
class RecedingPlan:
    verdict: Verdict
    time_steps: np.ndarray  # (T,)
    states: np.ndarray  # (T, 5) KS centre states x, y, delta, v, psi
    goal_time_step: Optional[int]
    stages: tuple[StageRecord, ...]
    notes: tuple[str, ...]
    seconds: float
    options: RecedingOptions
    route: Optional[Route] = None
    fallbacks: int = 0
    brake: float = 0.0  # the fail-safe deceleration used (m/s^2)
    #: the assumption the plan's safety rests on beyond the stated model (the follower rule), or None
    assumption: Optional[str] = None
    #: what stopped an inconclusive plan: "interrupt", "time limit", "state budget", "memory budget"
    stopped_by: Optional[str] = None
    #: no_safe_plan: the obstacle and time step that defeat every action sequence, and what was tried
    explanation: dict = field(default_factory=dict)
    #: which wall-clock or memory limit decided the plan ("time limit", "retry time", "memory budget"), when
    #: one did: a plan stopped by it, or retries it cut short (the same task may then plan differently on
    #: a faster or less loaded machine); None: the plan does not depend on the machine's speed
    limited_by: Optional[str] = None
    #: stages whose best run started with the hardest brake, not solved again with the richer action set: the
    #: plan had it off (``richer_on_brake`` False), or, in the first plan when ``richer_first`` is False, the
    #: stage was not behind its schedule
    richer_skipped: int = 0

    @property
    def safe(self) -> bool:
        """Safe in the stated model, without assumption."""
        return Verdict(self.verdict).safe and len(self.time_steps) > 0

    @property
    def has_trajectory(self) -> bool:
        """A committed trajectory to write: safe, or safe under :attr:`assumption`."""
        return Verdict(self.verdict).has_trajectory and len(self.time_steps) > 1

    @property
    def committed_steps(self) -> int:
        return max(len(self.time_steps) - 1, 0)

    def trajectory(self, task: PlanningTask):
        """The committed trajectory as an :class:`~commonupproad.commonroad.trajectory.EgoTrajectory`."""
        from ..commonroad.trajectory import make_trajectory

        s = self.states
        return make_trajectory(task, self.time_steps, s[:, 0], s[:, 1], s[:, 4], s[:, 3], s[:, 2],
                               self.goal_time_step)


class StageGame(TimedGame):
    """A TimedGame that starts from a given fixed-point state and time step, sharing ``base``'s predicates."""

    def __init__(self, base: TimedGame, q0: np.ndarray, time_step: int, horizon: int,
                 options: Optional[GameOptions] = None):
        from ..game.dynamics import make_dynamics

        self.task = base.task
        self.options = dataclasses.replace(options or base.options, horizon=int(horizon))
        self.dynamics = base.dynamics if options is None else make_dynamics(base.task, self.options)
        self.opponents = base.opponents
        self.predicates = base.predicates
        self.k = base.k
        self.period = base.period
        self.t0 = int(time_step)
        self._q0 = np.asarray(q0, dtype=np.int64).copy()
        x, y, th, v = (float(a[0]) for a in self.dynamics.pose(self.ego_real(self._q0[None, :])))
        self.initial_vehicle_state = VehicleState(self.t0, (x, y), th, v)

    def initial_state(self) -> np.ndarray:
        return self._q0.copy()


def _stage_dp(graph: GameGraph, allowed: list[np.ndarray], cost: GoalCost, terminal_periods: float,
              deadline: Optional[Deadline] = None):
    """Best action per state and layer: exact DP of per-period costs, the goal ending a run at cost 0."""
    game = graph.game
    h = len(graph.succ)

    def per_state(g, t, states):
        x, y, th, v = g.dynamics.pose(g.ego_real(states))
        return cost(x, y, th, v, g.time_step(t)) * g.period

    values = per_state(game, h, graph.layers[h]) * terminal_periods if len(graph.layers[h]) else np.zeros(0)
    best: list[np.ndarray] = [np.zeros(0, dtype=np.int64)] * h
    value0 = np.inf
    for t in range(h - 1, -1, -1):
        c = transition_costs(graph, t, per_state)
        c[graph.goal_safe[t]] = 0.0
        _, values, best[t] = blocked_dp(graph, t, graph.goal_safe[t], c, values, allowed[t], True, 1e9, np.inf,
                                        deadline, "the stage's DP")
    if len(values):
        value0 = float(values[0])
    return best, value0


def _follow(graph: GameGraph, allowed: list[np.ndarray], best: list[np.ndarray]):
    """The DP's run from the root: fixed-point states, actions, the period in which the goal holds."""
    run = follow(graph, allowed, lambda t, i, permitted: int(best[t][i]), stop_at_goal=True, goal=graph.goal_safe)
    return run.qstates, list(run.actions), run.goal_step


def _substeps(game: TimedGame, qstates: np.ndarray, actions: list[int], t_first: int) -> tuple[np.ndarray, np.ndarray]:
    """Real KS states (n * k, 5) at every scenario time step of the periods played from ``t_first``, and the
    inputs held over the step ending at each (n * k, 2): |acceleration|, |steering rate|."""
    out, held = [], []
    inputs = np.asarray(game.dynamics.inputs, dtype=float)
    for j, a in enumerate(actions):
        tr = game.successors(qstates[j][None, :], t_first + j, keep_sub=True)
        out.append(np.asarray(tr.sub[0, a, 0]))
        held.append(np.tile(np.abs(inputs[a, ::-1]), (len(out[-1]), 1)))
    if not out:
        return np.zeros((0, 5)), np.zeros((0, 2))
    return np.concatenate(out), np.concatenate(held)


def _curve_rate(task: PlanningTask, route: Optional[Route], real: Optional[np.ndarray], reach: float,
                seconds: float) -> float:
    """The steering rate (rad/s) that turns the steering angle of the KS state ``real`` into the angle
    ``atan(wheelbase * curvature)`` of the route anywhere within ``reach`` m ahead, in ``seconds`` (0 without a
    route or a state)."""
    if route is None or real is None or seconds <= 0:
        return 0.0
    s0 = float(route.locate(np.array([real[0]]), np.array([real[1]]))[0][0])
    s = np.arange(s0, s0 + max(reach, 0.0) + 0.5, 0.5)
    delta = np.arctan(task.ego.vehicle.wheelbase * route.curvature(s))
    return float(np.max(np.abs(delta - float(real[2])))) / seconds


def _steering_rates(options: GameOptions, task: PlanningTask, v: float, ropts: RecedingOptions,
                    level: int, route: Optional[Route] = None,
                    real: Optional[np.ndarray] = None) -> Optional[tuple[float, ...]]:
    """Steering rates of a stage at escalation ``level`` (None: the level adds nothing new).

    Level 0: ``-r, 0, +r`` with ``r`` the speed-adaptive rate (see ``lateral_step``), raised to the rate the
    route's curvature ahead needs (see ``curve_periods``, :func:`_curve_rate`; ``real`` is the stage's KS
    start state); level 1 (a stage without a strategy is solved again with it): ``0, +-r, +-3r, +-r_max``,
    capped at the preset's ``r_max`` -- enough to swerve or to take a tight curve at speed.
    """
    inputs = np.asarray(options.inputs, dtype=float)
    r_max = float(np.max(np.abs(inputs[:, 0])))
    r = r_max
    if ropts.lateral_step is not None and v >= 1e-3:
        period = options.period_steps * task.dt
        r = min(r_max, ropts.lateral_step * task.ego.vehicle.wheelbase / (v * v * period))
        if ropts.curve_periods is not None and r < r_max:
            reach = v * period * (ropts.horizon + 1)  # about what the stage can drive
            r = max(r, min(r_max, _curve_rate(task, route, real, reach, ropts.curve_periods * period)))
        r = max(round(r, 3), 0.001)
    if level == 0:
        return (-r, 0.0, r)
    if level == 1 and r < r_max:
        mags = sorted({r, min(round(3 * r, 3), r_max), r_max})
        return tuple([-m for m in reversed(mags)] + [0.0] + mags)
    return None


def _stage_options(options: GameOptions, task: PlanningTask, v: float, ropts: RecedingOptions,
                   level: int = 0, route: Optional[Route] = None,
                   real: Optional[np.ndarray] = None, fine: bool = False) -> Optional[GameOptions]:
    """The stage's action set: the preset's accelerations (plus ``hard_brake``) times the steering rates of
    :func:`_steering_rates` at ``level``; None at level 0 when that is the preset's own action set.
    ``fine``: the accelerations also hold the midpoint between each two neighbouring ones (finer braking and
    speeding up), and the steering rates are those of level 1 where it adds any (else of level 0)."""
    inputs = np.asarray(options.inputs, dtype=float)
    accs = sorted(set(float(a) for a in inputs[:, 1]))
    if ropts.hard_brake is not None and -ropts.hard_brake not in accs:
        accs = sorted(accs + [-float(ropts.hard_brake)])
    if fine:
        accs = sorted(set(accs) | {round(0.5 * (a + b), 3) for a, b in zip(accs, accs[1:])})
        rates = _steering_rates(options, task, v, ropts, 1, route, real) or \
            _steering_rates(options, task, v, ropts, 0, route, real)
        return options.with_(inputs=tuple((float(d), a) for d in rates for a in accs), action_names=())
    rates = _steering_rates(options, task, v, ropts, level, route, real)
    if rates is None:
        return None
    r_max = float(np.max(np.abs(inputs[:, 0])))
    if level == 0 and rates[-1] >= r_max and len(accs) == len(set(inputs[:, 1])):
        return None
    grid = tuple((float(d), a) for d in rates for a in accs)
    return options.with_(inputs=grid, action_names=())


def _goal_off_road(task: PlanningTask) -> Optional[float]:
    """Distance (m) of the goal's position area from the drivable area when they are disjoint, else None."""
    area = task.goal.position_area
    if area is None or area.is_empty or any(g.position is None for g in task.goal.states):
        return None
    road = task.road.drivable_area
    return None if area.intersects(road) else float(area.distance(road))


def _solve_stage(graph: GameGraph, failsafe: Optional[FailSafe], h: int, deadline: Optional[Deadline] = None,
                 fail_safe_terminals: Optional[list] = None):
    """``control: A[ safe U (goal or fail-safe terminal) ]`` on a stage's graph (``failsafe`` None: any safe
    terminal).  Returns (satisfied, allowed actions per layer or None, terminals, fail-safe terminals).
    ``deadline`` is consulted between blocks of terminal states and of every layer (TimeLimitReached).
    ``fail_safe_terminals``: a list the terminal states' fail-safe mask (N_h,) bool is appended to."""
    if not (graph.complete and graph.root_safe):
        return False, None, 0, 0
    term = graph.layers[h]
    if failsafe is None:
        fs = np.ones(len(term), dtype=bool)
    else:
        fs = np.zeros(len(term), dtype=bool)
        for lo, hi in blocks(len(term), FAILSAFE_BLOCK):
            stop_at_deadline(graph, deadline, "the fail-safe check of the terminal states", 0)
            if hi > lo:
                fs[lo:hi] = failsafe.check_fixed(term[lo:hi], graph.game.time_step(h))
    if fail_safe_terminals is not None:
        fail_safe_terminals.append(fs)
    target = [g.copy() for g in graph.goal_safe]
    last_succ = graph.succ[h - 1]
    stored = last_succ >= 0
    target[h - 1][stored] |= fs[last_succ[stored]]
    res = solve(dataclasses.replace(graph, goal_safe=target), "A[ safe U goal ]", name="safe_failsafe",
                deadline=deadline)
    return res.satisfied, (res.strategy.allowed if res.satisfied else None), len(term), int(fs.sum())


#: terminal states per call of the fail-safe check (the deadline is consulted between calls)
FAILSAFE_BLOCK = 8192

#: StageRecord.steering_level of a stage played with the richer action set (``RecedingOptions.richer_on_brake``)
RICHER = 2


def _hardest_brake(game: TimedGame, action: int) -> bool:
    """Whether ``action`` brakes with the stage's hardest braking action (its lowest, negative acceleration)."""
    accs = np.asarray(game.dynamics.inputs, dtype=float)[:, 1]
    return bool(accs[action] < 0 and accs[action] <= float(np.min(accs)))


def _richer_stage(task: PlanningTask, options: GameOptions, ropts: RecedingOptions, route: Optional[Route],
                  base: TimedGame, q: np.ndarray, ts: int, h: int, real: np.ndarray, budget: "_Budget",
                  solved: Optional["_StageCache"], failsafe: FailSafe, cost: GoalCost, max_states: int):
    """The stage from ``q`` at ``ts`` over ``h`` periods with the richer action set (``_stage_options(fine=True)``),
    explored up to ``max_states`` states, solved for ``A[ safe U (goal or fail-safe terminal) ]`` and its best run
    found by the DP, as the default stage is.  Returns ((game, graph, allowed, terminals, fail-safe terminals,
    fixed-point states, actions, goal period, value) or None when it has no strategy or a limit stopped it --
    the default stage's run stays: it is safe on its own --, the states its exploration counts)."""
    stage_opts = _stage_options(options, task, float(real[3]), ropts, 0, route, real, fine=True)
    game = StageGame(base, q, ts, h, stage_opts)
    cap = max(min(int(max_states), ropts.max_states_per_stage, budget.states), 1)
    key = (q.tobytes(), int(ts), h, stage_opts, cap, failsafe.identity() if ropts.failsafe else None)
    hit = solved.get(key) if solved is not None else None
    try:
        if hit is not None:  # counted as if explored: a retry plans as it would have without the cache
            graph, (ok, allowed, terms, fs_count), _ = hit
        else:
            graph = explore(game, Limits(max_states=cap, time_limit=max(budget.left(), 0.01),
                                         max_memory_gb=budget.memory_gb))
            budget.states -= graph.stats.states
            if graph.stats.stopped_by == "interrupt":  # Ctrl-C: the plan stops, as in any stage
                raise KeyboardInterrupt
            if not graph.complete:
                return None, int(graph.stats.states)
            masks: list = []
            ok, allowed, terms, fs_count = _solve_stage(graph, failsafe if ropts.failsafe else None, h,
                                                        budget.until(), masks)
            if solved is not None:
                solved.put(key, (graph, (ok, allowed, terms, fs_count), masks))
        used = int(graph.stats.states)
        if not ok:
            return None, used
        best, value = _stage_dp(graph, allowed, cost, ropts.terminal_periods, budget.until())
    except TimeLimitReached:
        return None, cap
    qs, acts, goal_period = _follow(graph, allowed, best)
    if not acts:
        return None, used
    return (game, graph, allowed, terms, fs_count, qs, acts, goal_period, value), used


class _StageCache:
    """Explored and solved stage games by (fixed-point state, time step, horizon, stage options, whether the
    state budget capped it, the fail-safe check's identity), shared by the plans of one task (its retries): a
    retry whose stage starts where an earlier plan's did, with the same options, gets the same graph and
    strategy (exploration and solving are deterministic) without redoing them.  At most ``max_states`` states
    are held (the oldest stages are dropped first)."""

    def __init__(self, max_states: int = 2_000_000):
        self.max_states = int(max_states)
        self._items: dict = {}
        self._states = 0
        self.hits = 0

    def get(self, key):
        try:
            got = self._items.get(key)
        except TypeError:  # unhashable options: never shared
            return None
        if got is not None:
            self.hits += 1
        return got

    def put(self, key, value) -> None:
        n = int(value[0].stats.states)
        if n > self.max_states:
            return
        try:
            hash(key)
        except TypeError:
            return
        while self._items and self._states + n > self.max_states:
            old = next(iter(self._items))
            self._states -= int(self._items.pop(old)[0].stats.states)
        self._items[key] = value
        self._states += n


@dataclass
class _Budget:
    """What is left of the caller's limits, shared by every stage of every plan (retries included)."""

    states: int
    deadline: float  # perf_counter time
    memory_gb: float
    progress: bool = False
    seconds: float = 0.0  # the time limit the deadline stands for

    def left(self) -> float:
        return self.deadline - time.perf_counter()

    def until(self) -> Deadline:
        return Deadline(self.deadline, self.seconds)


def plan_receding(task: PlanningTask, options: Optional[GameOptions] = None, route: Optional[Route] = None,
                  ropts: Optional[RecedingOptions] = None, limits: Optional[Limits] = None) -> RecedingPlan:
    """Plan from the task's initial state until the goal is reached or its time interval has passed.

    ``limits`` bound the whole planning: ``max_states`` counts the states explored by every stage of every plan
    (retries included), ``time_limit`` the seconds (together with ``ropts.time_limit``: the smaller counts);
    when either runs out, or on Ctrl-C, the verdict is ``inconclusive``.

    The first plan uses ``ropts``' guidance schedule; while it misses the goal, each of
    ``ropts.retry_schedules``, ``retry_horizons`` and ``retry_overrides`` (the overrides first when the schedule
    is tight, :func:`_tight_schedule`) is planned afresh (every plan is safe on its own) until one reaches the goal
    or ``retry_states`` states have been explored.  The first plan reaching the goal is returned, else the first.
    """
    start = time.perf_counter()
    ropts = (ropts or RecedingOptions()).validate()
    limits = limits or Limits(time_limit=ropts.time_limit)
    until = start + min(float(limits.time_limit), ropts.time_limit)
    if limits.deadline is not None:
        until = min(until, float(limits.deadline))
    budget = _Budget(int(limits.max_states), until, float(limits.max_memory_gb), bool(limits.progress),
                     min(float(limits.time_limit), ropts.time_limit))
    off = _goal_off_road(task)
    if off is not None:  # no trajectory on the road can reach it: say so instead of driving around
        s0 = task.ego.initial_state
        real = np.array([[s0.position[0], s0.position[1], 0.0, s0.velocity, s0.orientation]])
        return RecedingPlan(SAFE_NO_GOAL, np.array([s0.time_step], dtype=np.int64), real, None, (),
                            (f"the goal's position area lies {off:.2f} m outside the drivable area (the union of "
                             "the lanelets): the ego's centre cannot get into it on the road, so no plan was "
                             "made",), time.perf_counter() - start, ropts, route)
    retries = [dict(early_depth=d, arrive_fraction=f) for d, f in ropts.retry_schedules]
    retries += [dict(horizon=ropts.horizon + e) for e in ropts.retry_horizons if e > 0]
    overrides = [dict(o) for o in ropts.retry_overrides]
    lead: Optional[dict] = None  # on a tight schedule the first plan already uses the first override
    if overrides and ropts.failsafe and _tight_schedule(task, route, ropts, options):
        lead = overrides.pop(0)
        retries = overrides + [{}] + retries  # {}: the options as given, tried right after
    else:
        retries = retries + overrides
    first_ropts = ropts if lead is None else dataclasses.replace(
        ropts, **lead, retry_schedules=(), retry_horizons=(), retry_overrides=()).validate()
    richer_later = ropts.richer_on_brake and not ropts.richer_first  # the first plan: only behind its schedule
    solved = _StageCache()  # stage games a retry meets again (same state, step and options) are not redone
    first = _plan_once(task, options, route, first_ropts, start, budget, solved,
                       richer_mode="behind" if richer_later else None)
    if lead is not None:
        what = ", ".join(f"{k}={v}" for k, v in lead.items())
        first = dataclasses.replace(first, notes=(f"the route at its advisory speed leaves little of the goal's "
                                                  f"time window: the first plan uses {what}",) + first.notes)
    guided = any(s.kind in (PLANNED, GOAL) for s in first.stages)  # else the guidance changed nothing
    if first.verdict in (GOAL_REACHED, PLAN_INCONCLUSIVE) or not ropts.failsafe or not guided:
        return _under_rule(first, ropts)
    if richer_later and first.richer_skipped:  # first, the same plan with the richer stages it went without
        retries = [dict(lead or {}, richer_on_brake=True)] + retries
    tried = 1
    limited_by = None  # a retry the clock cut short or stopped might have reached the goal
    for change in retries:
        elapsed = time.perf_counter() - start
        if ropts.retry_time is not None and elapsed >= ropts.retry_time \
                and ropts.retry_time < min(ropts.time_limit, budget.deadline - start):
            limited_by = "retry time"
            break
        if elapsed >= ropts.time_limit or budget.left() <= 0:
            limited_by = "time limit"
            break
        if int(limits.max_states) - budget.states >= ropts.retry_states or budget.states <= 0:
            break
        alt = dataclasses.replace(ropts, **change, retry_schedules=(), retry_horizons=(),
                                  retry_overrides=()).validate()
        plan = _plan_once(task, options, route, alt, start, budget, solved)
        tried += 1
        if plan.verdict == GOAL_REACHED:
            what = ", ".join(f"{k}={v}" for k, v in change.items()) or "the options as given"
            note = f"retry {tried - 1} of {len(retries)} ({what}) reached the goal; the earlier plans did not"
            return _under_rule(dataclasses.replace(plan, notes=plan.notes + (note,), limited_by=limited_by,
                                                   seconds=time.perf_counter() - start), ropts)
        if plan.stopped_by in ("time limit", "memory budget"):
            limited_by = plan.stopped_by
    note = f"{tried} guidance schedule(s) tried, none reached the goal; the first plan is reported"
    if limited_by is not None:
        note += f" (retries cut short by the {limited_by})" if tried > 1 else ""
        notes = ((note,) if tried > 1 else (f"no retry started: the {limited_by} had passed",)) + first.notes
    else:
        notes = ((note,) if tried > 1 else ()) + first.notes
    return _under_rule(dataclasses.replace(first, notes=notes, limited_by=limited_by,
                                           seconds=time.perf_counter() - start), ropts)


def _tight_schedule(task: PlanningTask, route: Optional[Route], ropts: RecedingOptions,
                    options: Optional[GameOptions]) -> bool:
    """Whether driving the route at its advisory speed (``curve_lateral``; accelerating at the preset's largest
    acceleration) from the initial state needs more than ``schedule_slack`` of the time to the goal's last time
    step to reach the goal's stretch (:meth:`Route.min_time`): :func:`_behind_schedule` at the start."""
    s0 = task.ego.initial_state
    real = np.array([s0.position[0], s0.position[1], 0.0, s0.velocity, s0.orientation], dtype=float)
    return _behind_schedule(task, route, ropts, options, real, s0.time_step)


def _behind_schedule(task: PlanningTask, route: Optional[Route], ropts: RecedingOptions,
                     options: Optional[GameOptions], real: np.ndarray, ts: int) -> bool:
    """Whether driving the route at its advisory speed (``curve_lateral``; accelerating at the preset's largest
    acceleration) from the state ``real`` (5,) at time step ``ts`` needs more than ``schedule_slack`` of the time
    left to the goal's last time step to reach the goal's stretch (:meth:`Route.min_time`)."""
    if route is None or route.goal_s is None:
        return False
    available = (task.goal.time_interval.end - ts) * task.dt * ropts.schedule_slack
    s = float(route.locate(np.array([real[0]]), np.array([real[1]]))[0][0])
    inputs = np.asarray((options or preset("default")).inputs, dtype=float)
    accel = max(float(np.max(inputs[:, 1])), 0.5)
    return route.min_time(s, route.goal_s[0], float(real[3]), ropts.curve_lateral, accel) > available


def _under_rule(plan: RecedingPlan, ropts: RecedingOptions) -> RecedingPlan:
    """A plan made under the follower rule is safe only under its assumption: say so in the verdict."""
    if ropts.rear_end != "follower" or not Verdict(plan.verdict).safe:
        return plan
    what = "reaches the goal" if plan.verdict == GOAL_REACHED else "does not reach the goal"
    return dataclasses.replace(plan, verdict=SAFE_UNDER_ASSUMPTION, assumption=FOLLOWER_ASSUMPTION,
                               notes=plan.notes + (f"the plan {what} and is safe only under the follower "
                                                   f"assumption: {FOLLOWER_ASSUMPTION}",))


def _plan_once(task: PlanningTask, options: Optional[GameOptions], route: Optional[Route],
               ropts: RecedingOptions, start: float, budget: _Budget,
               solved: Optional["_StageCache"] = None, richer_mode: Optional[str] = None) -> RecedingPlan:
    """One receding-horizon plan with ``ropts``' guidance schedule, within what is left of ``budget``.
    ``solved``: the stage games explored and solved by earlier plans of the same task (reused, not redone).
    ``richer_mode``: at which braking stages the richer action set is tried: "always", "behind" (only behind the
    schedule, :func:`_behind_schedule`) or "never"; None: "always" when ``ropts.richer_on_brake``, else "never"."""
    richer_mode = richer_mode or ("always" if ropts.richer_on_brake else "never")
    if richer_mode not in ("always", "behind", "never"):
        raise ArgumentError(f"unknown richer mode {richer_mode!r}")
    options = (options or preset("default")).validate()
    if options.dynamics != "ks":
        raise InputError("the receding-horizon planner needs the KS model (presets 'default' or a ks preset)")
    if options.opponents != "replay":
        raise InputError("the receding-horizon planner replays the obstacles' predictions (--opponents replay)")
    k, dt = options.period_steps, task.dt
    t0 = task.ego.initial_state.time_step
    ti = task.goal.time_interval
    plan_end = int(min(ti.end, t0 + ropts.max_plan_steps))
    brake = ropts.brake if ropts.brake is not None else default_brake(task.ego.vehicle)
    v_cap = options.v_max if options.v_max is not None else task.ego.vehicle.v_max
    brake_steps = int(math.ceil(v_cap / max(brake, 1e-9) / dt)) + 2
    until = max(task.prediction_horizon, t0)
    extra = max((e for _, e in ropts.escalation), default=0)
    last = max(plan_end + (ropts.horizon + extra) * k + brake_steps, until) + k
    base = TimedGame(task, options.with_(horizon=int(math.ceil((last - t0) / k))))
    failsafe = FailSafe(base, brake, until=until, rear_end=ropts.rear_end, manoeuvres=ropts.manoeuvres)
    cost = GoalCost(task, route, ropts)
    dyn = base.dynamics

    q = base.initial_state()
    ts = t0
    states = [base.ego_real(q[None, :])[0]]
    steps = [t0]
    held = [np.zeros(2)]  # per state: |acceleration|, |steering rate| held over the step that ends in it
    stages: list[StageRecord] = []
    notes: list[str] = []
    pending = None  # (game, qstates, actions, first period index) of the last stage's uncommitted rest
    fallbacks = 0
    richer_left = ropts.richer_states  # states the plan's richer stages may still explore
    richer_skipped = 0
    verdict = None
    goal_ts = None
    stopped_by = None

    def record(kind, n_periods, n_steps, acts, states_n=0, terms=0, fs=0, secs=0.0, at=None, names=None, level=0,
               horizon=0):
        names = names or base.action_names
        s = at if at is not None else states[-1]
        stages.append(StageRecord(len(stages), int(steps[-1 - n_steps] if n_steps else steps[-1]), kind,
                                  n_periods, n_steps, tuple(names[a] for a in acts), states_n, terms,
                                  fs, round(secs, 4), {"x": round(float(s[0]), 3), "y": round(float(s[1]), 3),
                                                       "orientation": round(float(s[4]), 4),
                                                       "velocity": round(float(s[3]), 3),
                                                       "steering_angle": round(float(s[2]), 4)}, level, horizon))

    def append(sub: np.ndarray, inputs: np.ndarray) -> Optional[int]:
        first = steps[-1] + 1
        for j, row in enumerate(sub):
            states.append(np.asarray(row, float))
            held.append(np.asarray(inputs[j], float))
            steps.append(first + j)
        if len(sub) == 0:
            return None
        x, y, th, v = sub[:, 0], sub[:, 1], sub[:, 4], sub[:, 3]
        hits = task.goal.reached_many(np.arange(first, first + len(sub)), x, y, th, v)
        return int(first + np.argmax(hits)) if hits.any() else None

    def brake_here(real: np.ndarray, kind: str) -> Optional[int]:
        nonlocal q, ts
        man = failsafe.manoeuvre(real, ts)
        notes.append(f"time step {ts}: the fail-safe manoeuvre {man.kind!r} is executed ({len(man.states)} steps)")
        hit = append(man.states, np.tile(failsafe.inputs_bound(man.kind), (len(man.states), 1)))
        q = dyn.to_fixed(states[-1][None, :])[0] if base.opponents.count == 0 else q
        states[-1] = base.ego_real(q[None, :])[0]  # continue from the rounded standstill, as the game does
        ts = steps[-1]
        record(kind, 0, len(man.states), [])
        return hit

    try:
        while verdict is None:
            if ts >= plan_end:
                verdict = SAFE_NO_GOAL
                notes.append(f"the goal's time interval ended (time step {plan_end}) before the goal was reached")
                break
            if budget.left() <= 0:
                verdict, stopped_by = PLAN_INCONCLUSIVE, "time limit"
                notes.append(f"stopped by the time limit of {budget.seconds:g} s at time step {ts}")
                break
            if budget.states <= 0:
                verdict, stopped_by = PLAN_INCONCLUSIVE, "state budget"
                notes.append(f"state budget exhausted at time step {ts}")
                break
            t_stage = time.perf_counter()
            level, ok = 0, False
            tried = []
            losing = None  # (graph, its terminals' fail-safe mask) of the last stage game tried
            for level, extra in ((0, 0),) + tuple(ropts.escalation):  # richer stages while one has no strategy
                stage_opts = _stage_options(options, task, float(states[-1][3]), ropts, level, route, states[-1])
                if level > 0 and stage_opts is None:
                    continue
                h = ropts.horizon + extra
                game = StageGame(base, q, ts, h, stage_opts)
                cap = min(ropts.max_states_per_stage, budget.states)
                key = (q.tobytes(), int(ts), h, stage_opts, cap >= ropts.max_states_per_stage,
                       failsafe.identity() if ropts.failsafe else None)
                hit = solved.get(key) if solved is not None else None
                if hit is not None:
                    graph, (ok, allowed, terms, fs_count), masks = hit
                else:
                    graph = explore(game, Limits(max_states=cap, time_limit=max(budget.left(), 0.01),
                                                 max_memory_gb=budget.memory_gb))
                    budget.states -= graph.stats.states
                stopped = graph.stats.stopped_by
                if stopped in ("interrupt", "time limit", "memory budget") or (
                        stopped == "state budget" and cap < ropts.max_states_per_stage):
                    break
                if hit is None:
                    masks = []
                    try:
                        ok, allowed, terms, fs_count = _solve_stage(graph, failsafe if ropts.failsafe else None, h,
                                                                    budget.until(), masks)
                    except TimeLimitReached as stop:
                        ok, phase = False, stop.phase
                        break
                    if solved is not None and graph.complete:
                        solved.put(key, (graph, (ok, allowed, terms, fs_count), masks))
                tried.append({"horizon_periods": h, "steering_level": level, "actions": len(game.action_names),
                              "steering_rates": sorted({float(r) for r, _ in game.options.inputs}),
                              "states": int(graph.stats.states), "terminals": int(terms),
                              "failsafe_terminals": int(fs_count), "strategy": bool(ok)})
                losing = (graph, masks[0] if masks else None)
                if ok or not graph.root_safe:
                    break
            stopped = graph.stats.stopped_by
            if stopped == "time limit" and graph.complete:  # the stage's fixpoint or fail-safe check
                verdict, stopped_by = PLAN_INCONCLUSIVE, stopped
                notes.append(f"time step {ts}: stopped by the time limit during {phase} of a stage "
                             f"({graph.stats.states} states)")
                break
            if not ok and (stopped in ("interrupt", "time limit", "memory budget") or (
                    stopped == "state budget" and cap < ropts.max_states_per_stage)):
                verdict, stopped_by = PLAN_INCONCLUSIVE, stopped
                what = {"interrupt": "interrupted (Ctrl-C)", "state budget": "the state budget was exhausted"}.get(
                    stopped, f"stopped by the {stopped}")
                notes.append(f"time step {ts}: {what} while exploring a stage ({graph.stats.states} states)")
                break
            if not ok:
                if not graph.complete:
                    why = "the stage's exploration stopped by " + str(graph.stats.stopped_by)
                elif not graph.root_safe:
                    where = "off the road" if graph.root_offroad else "in collision"
                    why = f"the state is {where}" + (
                        " (a replayed obstacle ran into the ego: the fail-safe check's follower rule exempts "
                        "vehicles from behind)" if stages and ropts.rear_end == "follower" else "")
                else:
                    why = f"no strategy keeps the {h}-period stage safe up to a fail-safe terminal state"
                if graph.complete and not graph.root_safe and stages:
                    verdict = NO_SAFE_PLAN  # the committed trajectory ends in an (exempted) follower collision
                    notes.append(f"time step {ts}: {why}")
                    break
                if not ropts.failsafe:
                    verdict = NO_SAFE_PLAN
                    notes.append(f"time step {ts}: {why} (trapped: without fail-safe terminals there is no fallback)")
                    break
                if fallbacks >= ropts.max_fallbacks:
                    verdict = SAFE_NO_GOAL if stages else NO_SAFE_PLAN
                    notes.append(f"time step {ts}: {why}; stopped after {fallbacks} fallbacks")
                    break
                fallbacks += 1
                if pending is not None:  # the previous stage's rest ends in a fail-safe terminal state
                    pgame, pqs, pacts, pfirst = pending
                    pending = None
                    sub, sub_inputs = _substeps(pgame, pqs, pacts, pfirst)
                    goal_ts = append(sub, sub_inputs)
                    q = pqs[-1]
                    states[-1] = pgame.ego_real(q[None, :])[0]
                    ts = steps[-1]
                    record(FALLBACK, len(pacts), len(sub), pacts, names=pgame.action_names)
                    notes.append(f"time step {stages[-1].time_step}: {why}; executing the previous stage's safe "
                                 "continuation and its fail-safe manoeuvre")
                    if goal_ts is not None:
                        verdict = GOAL_REACHED
                        break
                elif not (graph.root_safe and failsafe.check(states[-1][None, :], ts)[0]):
                    verdict = SAFE_NO_GOAL if stages else NO_SAFE_PLAN
                    notes.append(f"time step {ts}: {why}, and braking from here is not fail-safe")
                    break
                else:
                    notes.append(f"time step {ts}: {why}; braking to a standstill (the fail-safe manoeuvre)")
                goal_ts = brake_here(states[-1], BRAKE)
                if goal_ts is not None:
                    verdict = GOAL_REACHED
                continue
            cost.reset(float(states[-1][0]), float(states[-1][1]), ts)
            try:
                best, value = _stage_dp(graph, allowed, cost, ropts.terminal_periods, budget.until())
            except TimeLimitReached as stop:
                verdict, stopped_by = PLAN_INCONCLUSIVE, "time limit"
                notes.append(f"time step {ts}: stopped by the time limit during {stop.phase} "
                             f"({graph.stats.states} states)")
                break
            qs, acts, goal_period = _follow(graph, allowed, best)
            braking = goal_period is None and bool(acts) and _hardest_brake(game, acts[0])
            try_richer = braking and (richer_mode == "always" or richer_mode == "behind" and _behind_schedule(
                task, route, ropts, options, states[-1], ts))
            if braking and not try_richer:
                richer_skipped += 1
            elif try_richer and richer_left > 0:
                richer, used = _richer_stage(task, options, ropts, route, base, q, ts, h, states[-1], budget,
                                             solved, failsafe, cost, richer_left)
                richer_left -= used
                if richer is not None and richer[-1] < value - 1e-9:
                    game, graph, allowed, terms, fs_count, qs, acts, goal_period, value = richer
                    level = RICHER
            n_commit = goal_period if goal_period is not None else min(ropts.commit, len(acts))
            if n_commit == 0:  # cannot happen under a satisfied strategy; guard against an empty commit
                verdict = SAFE_NO_GOAL
                notes.append(f"time step {ts}: the stage's strategy permits no action")
                break
            sub, sub_inputs = _substeps(game, qs, acts[:n_commit], 0)
            s_start = states[-1]
            hit = append(sub, sub_inputs)
            q = qs[n_commit]
            ts = steps[-1]
            pending = (game, qs[n_commit:], acts[n_commit:], n_commit) if n_commit < len(acts) else None
            record(GOAL if hit is not None else PLANNED, n_commit, len(sub), acts[:n_commit], graph.stats.states,
                   terms, fs_count, time.perf_counter() - t_stage, names=game.action_names, level=level,
                   horizon=h, at=s_start)
            if hit is not None:
                goal_ts, verdict = hit, GOAL_REACHED
    except INTERRUPTS as interrupt:
        if not is_interrupt(interrupt):
            raise
        verdict, stopped_by = PLAN_INCONCLUSIVE, "interrupt"
        notes.append(f"interrupted (Ctrl-C) at time step {ts}")
        pending = None
    explanation = {}
    if verdict == NO_SAFE_PLAN and ropts.failsafe:
        explanation = _explain(failsafe, states[-1], ts, tried if "tried" in locals() else [], ropts, task.dt * k,
                               losing if "losing" in locals() else None)
        notes.append(explanation["summary"])
    n = min(len(steps), len(states), len(held))  # an interrupt may fall between the appends
    arr_steps = np.array(steps[:n], dtype=np.int64)
    arr_states = np.array(states[:n], dtype=float)
    arr_held = np.array(held[:n], dtype=float)
    if goal_ts is not None:
        keep = arr_steps <= goal_ts
        arr_steps, arr_states, arr_held = arr_steps[keep], arr_states[keep], arr_held[keep]
    if Verdict(verdict).safe and len(arr_steps) > 1:
        # the committed trajectory itself, sample by sample -- and in a continuous-time game between the samples
        # too, with the inputs held over each step -- against the road and every obstacle (followers too,
        # whatever the rule): what CommonRoad's checker judges
        bad = failsafe.first_violation(arr_states[1:], arr_steps[1:], start=arr_states[0], inputs=arr_held[1:])
        if bad is not None:
            verdict = NO_SAFE_PLAN
            notes.append(f"time step {bad[0]}: the committed trajectory is not safe: {bad[1]}"
                         + (" (the follower rule exempted it in the fail-safe manoeuvre)"
                            if ropts.rear_end == "follower" else ""))
    return RecedingPlan(verdict, arr_steps, arr_states, goal_ts, tuple(stages), tuple(notes),
                        time.perf_counter() - start, ropts, route, fallbacks, brake, stopped_by=stopped_by,
                        explanation=explanation,
                        limited_by=stopped_by if stopped_by in ("time limit", "memory budget") else None,
                        richer_skipped=richer_skipped)


def _explain(failsafe: FailSafe, real: np.ndarray, ts: int, tried: list, ropts: RecedingOptions,
             period: float, losing: Optional[tuple] = None) -> dict:
    """Why there is no safe plan from ``real`` at ``ts``: what defeats each fail-safe manoeuvre (the obstacle or
    the road edge, and the time step), which stage horizons and action sets were tried, and -- from ``losing``,
    the last stage game tried and its terminals' fail-safe mask -- the game's counterexample: the time step by
    which every action sequence of the stage is defeated and the obstacle that defeats the longest-lasting
    ones (:mod:`.counterexample`)."""
    from .counterexample import counterexample

    defeated = _manoeuvre_defeats(failsafe, np.asarray(real, dtype=float), ts)
    first = min((d for d in defeated if d["time_step"] is not None), key=lambda d: d["time_step"], default=None)
    levels = sorted({t["horizon_periods"] for t in tried})
    summary = (f"no safe plan from time step {ts}: no strategy of the stages tried (horizons "
               f"{', '.join(str(h) for h in levels) or '-'} periods of {period:g} s -- no other period was tried; "
               f"{len(tried)} action sets, up to {max((t['actions'] for t in tried), default=0)} actions) keeps the "
               f"ego safe up to a fail-safe state, and every fail-safe manoeuvre from here is defeated")
    if first is not None:
        summary += f", first by {first['what'].replace('the ego ', '')} at time step {first['time_step']}"
    cex = None
    if losing is not None and losing[0].complete:
        graph, mask = losing

        def terminal_defeat(q: np.ndarray, t_step: int):
            last = [d for d in _manoeuvre_defeats(failsafe, graph.game.ego_real(q)[0], t_step)
                    if d["time_step"] is not None]
            best = max(last, key=lambda d: d["time_step"], default=None)
            return None if best is None else (int(best["time_step"]), best["what"])

        cex = counterexample(graph, win_terminal=mask, goal_wins=True, terminal_defeat=terminal_defeat)
        if cex is not None:
            summary += (f"; the game's counterexample (the last stage game tried: {graph.game.horizon} periods, "
                        f"{len(graph.game.action_names)} actions): {cex.summary}")
    return {"time_step": int(ts), "summary": summary, "tried": tried, "manoeuvres": list(failsafe.manoeuvres),
            "defeated_by": defeated, "rear_end": ropts.rear_end, "period_s": float(period),
            "other_periods_tried": False, "counterexample": cex.to_dict() if cex is not None else None}


def _manoeuvre_defeats(failsafe: FailSafe, real: np.ndarray, ts: int) -> list[dict]:
    """What defeats each fail-safe manoeuvre from the real state ``real`` (5,) at ``ts``: per manoeuvre and
    sample, its first violation (``FailSafe.first_violation``, between the samples too in continuous time)."""
    defeated = []
    for name in failsafe.manoeuvres:
        _, samples, stop, friction = failsafe.rollout_kind(name, real[None, :], ts)
        for c in range(len(samples)):
            moving = samples[c, : int(stop[c]) + 1]
            still = np.repeat(moving[-1:], max(failsafe.until - ts - len(moving), 0), axis=0) \
                if int(stop[c]) < samples.shape[1] else np.zeros((0, 5))
            run = np.vstack([moving, still])
            held = np.vstack([np.tile(failsafe.inputs_bound(name), (len(moving), 1)), np.zeros((len(still), 2))])
            bad = failsafe.first_violation(run, np.arange(ts + 1, ts + 1 + len(run)), start=real, inputs=held)
            if bad is None and not friction[c]:
                bad = (ts, "the friction circle is exceeded")
            if bad is not None:
                defeated.append({"manoeuvre": name, "time_step": bad[0], "what": bad[1]})
            elif not failsafe._safe_samples(samples[c: c + 1], stop[c: c + 1], friction[c: c + 1], ts, real[None, :],
                                            name)[0]:
                defeated.append({"manoeuvre": name, "time_step": None,
                                 "what": "beyond the predictions while still moving"})
    return defeated
