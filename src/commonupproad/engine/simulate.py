"""``simulate [<=T; N] {exprs} [under S]``: batched random runs of the game under a strategy.

Semantics (shared with the learner, :mod:`.learn`):

* All N runs advance together: one call of ``game.successors`` per step on the
  batch of running states (the game's numba kernels), actions chosen vectorised.
* The controller's choice: no strategy -> uniform among the actions the guards
  allow; a ``PermissiveStrategy`` -> uniform among the actions it permits; an
  ``OptimalStrategy`` -> its best action; a ``LearnedStrategy`` or ``QTree`` ->
  the least (``minimize``) or greatest Q-value among the allowed actions (and,
  for a strategy learned under a shield, the shield's), ties uniform.  A state
  the strategy does not know, or where it permits nothing, ends the run
  (``deadlock``).  Opponents pick their moves uniformly (UPPAAL's uniform choice).
* A run ends at an unsafe transition (a crash is terminal), at a deadlock, or
  after ``steps`` periods; it goes on after the goal, as verifyta's
  ``simulate`` does (``stop_at_goal`` of :func:`rollout` ends it there).
  After its end a run's state is repeated, its action and move are -1 and
  its flags False.
* ``unsafe[:, j]`` / ``goal[:, j]``: the transition into step ``j`` was unsafe /
  the goal held at some time step of it (``j = 0``: the initial state).
* Costs (for the learner): engine/dp.py's per-period cost until the period in
  which the goal is first reached safely (``goal_safe``), 0 afterwards; an
  unsafe transition costs ``crash_cost`` even if the goal holds in it (safety
  first, where the DP counts the goal).

Text form (:meth:`Simulation.to_text`), as verifyta prints ``simulate``
results: per expression a line ``name:``, then per run ``[i]: (t,v) (t,v) ...``
with ``t`` the game time in periods and ``v`` the fixed-point value, up to the
run's end.  :func:`parse_simulation_text` reads it back.
"""
from __future__ import annotations

import re
import weakref
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Callable, Optional

import numba
import numpy as np

from ..errors import InputError
from . import _learn_kernels as K
from .explore import _pack

#: cost charged for a crash when learning and evaluating (as engine/dp.py's default)
CRASH_COST = 1e6


class LayerIndex:
    """Vectorised lookup of fixed-point states (n, D) in per-layer state arrays (sorted packed keys)."""

    def __init__(self, layers: list[np.ndarray]):
        self.layers = layers
        self._cache: dict[int, tuple] = {}

    def _table(self, t: int):
        if t not in self._cache:
            rows = np.ascontiguousarray(self.layers[t], dtype=np.int64)
            if len(rows) == 0:
                self._cache[t] = ("empty",)
            else:
                lo, hi = rows.min(axis=0), rows.max(axis=0)
                span = hi - lo + 1
                if np.ceil(np.log2(span.astype(float) + 1)).sum() <= 62:
                    keys = _pack(rows, lo, span)
                    order = np.argsort(keys, kind="stable")
                    self._cache[t] = ("packed", lo, hi, span, keys[order], order)
                else:
                    self._cache[t] = ("dict", {r.tobytes(): i for i, r in enumerate(rows)})
        return self._cache[t]

    def lookup(self, t: int, q: np.ndarray) -> np.ndarray:
        """Index of every row of ``q`` in layer ``t`` (-1 if absent or ``t`` is beyond the layers)."""
        q = np.ascontiguousarray(np.atleast_2d(q), dtype=np.int64)
        out = np.full(len(q), -1, dtype=np.int64)
        if t >= len(self.layers) or len(q) == 0:
            return out
        table = self._table(t)
        if table[0] == "empty":
            return out
        if table[0] == "dict":
            return np.array([table[1].get(r.tobytes(), -1) for r in q], dtype=np.int64)
        _, lo, hi, span, keys, order = table
        inside = ((q >= lo) & (q <= hi)).all(axis=1)
        if not inside.any():
            return out
        k = _pack(np.ascontiguousarray(q[inside]), lo, span)
        pos = np.minimum(np.searchsorted(keys, k), len(keys) - 1)
        hit = keys[pos] == k
        sub = np.where(hit, order[pos], -1)
        out[np.flatnonzero(inside)] = sub
        return out


_INDEXES: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def layer_index(strategy) -> LayerIndex:
    """The (cached) LayerIndex of a strategy's layers."""
    index = _INDEXES.get(strategy)
    if index is None or index.layers is not strategy.layers:
        index = _INDEXES[strategy] = LayerIndex(strategy.layers)
    return index


Policy = Callable[[np.ndarray, int, np.ndarray, np.random.Generator], np.ndarray]


@dataclass(frozen=True, eq=False)
class Rollouts:
    """Raw result of a batch of runs (see the module docstring)."""

    states: np.ndarray  # (R, T+1, D) int64
    actions: np.ndarray  # (R, T) int64, -1 after the end
    moves: np.ndarray  # (R, T) int64
    unsafe: np.ndarray  # (R, T+1) bool
    goal: np.ndarray  # (R, T+1) bool
    cost: np.ndarray  # (R, T) float, NaN after the end, 0 after the goal; a crash costs crash_cost
    length: np.ndarray  # (R,) steps taken
    deadlock: np.ndarray  # (R,) the run ended because no action was permitted
    allowed: np.ndarray  # (R, T, A) the guards at states[:, t] while the run was going


def step_costs(game, t: int, nxt: np.ndarray, goal: np.ndarray, cost) -> np.ndarray:
    """Per-transition costs as engine/dp.py's ``transition_costs`` (``t``: the source layer)."""
    if cost == "time":
        return np.full(len(nxt), float(game.period))
    if cost == "distance":
        out = np.asarray(game.distance_to_goal(nxt), dtype=float) * game.period
        out[goal] = 0.0
        return out
    if callable(cost):
        return np.asarray(cost(game, t + 1, nxt), dtype=float).reshape(len(nxt))
    raise InputError(f"unknown cost {cost!r} (use 'distance', 'time' or a function)")


@contextmanager
def single_thread():
    """Run numba's parallel kernels on one thread: on batches of a few hundred states, waking the thread
    pool costs far more than it saves (measured: 0.5 ms vs 25-140 ms per step on a loaded 2-core VM)."""
    before = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        yield
    finally:
        numba.set_num_threads(before)


def rollout(game, policy: Policy, runs: int, steps: int, rng: np.random.Generator, cost="distance",
            crash_cost: float = CRASH_COST, stop_at_goal: bool = False, deadline=None) -> Rollouts:
    """Run ``runs`` copies of the game from its initial state for at most ``steps`` periods.

    ``deadline`` (a :class:`~.deadline.Deadline`) is consulted before every period: past it,
    :class:`~.deadline.TimeLimitReached` is raised."""
    with single_thread():
        return _rollout(game, policy, runs, steps, rng, cost, crash_cost, stop_at_goal, deadline)


def _rollout(game, policy, runs, steps, rng, cost, crash_cost, stop_at_goal, deadline=None) -> Rollouts:
    d = game.dim
    q0 = np.asarray(game.initial_state(), dtype=np.int64)
    states = np.empty((runs, steps + 1, d), dtype=np.int64)
    states[:] = q0
    actions = np.full((runs, steps), -1, dtype=np.int64)
    moves = np.full((runs, steps), -1, dtype=np.int64)
    unsafe = np.zeros((runs, steps + 1), dtype=bool)
    goal = np.zeros((runs, steps + 1), dtype=bool)
    costs = np.full((runs, steps), np.nan)
    length = np.zeros(runs, dtype=np.int64)
    deadlock = np.zeros(runs, dtype=bool)
    guards = np.zeros((runs, steps, game.n_actions), dtype=bool)
    off0, col0, goal0 = game.check_states(q0[None, :], 0)
    unsafe[:, 0] = bool(off0[0] or col0[0])
    goal[:, 0] = bool(goal0[0])
    achieved = np.full(runs, bool(goal0[0]) and not unsafe[0, 0])  # the goal was reached safely before
    active = np.full(runs, not (unsafe[0, 0] or (stop_at_goal and goal[0, 0])), dtype=bool)
    n_moves = game.n_moves
    for t in range(steps):
        if deadline is not None:
            deadline.check("simulation", t)
        idx = np.flatnonzero(active)
        states[:, t + 1] = states[:, t]
        if len(idx) == 0:
            continue
        cur = states[idx, t]
        tr = game.successors(cur, t)
        guards[idx, t] = tr.allowed
        acts = np.asarray(policy(cur, t, np.asarray(tr.allowed, dtype=bool), rng), dtype=np.int64)
        mv = rng.integers(0, n_moves, size=len(idx))
        stuck = acts < 0
        a = np.where(stuck, 0, acts)
        rows = np.arange(len(idx))
        nxt = tr.nxt[rows, a, mv]
        bad = tr.unsafe[rows, a, mv] & ~stuck
        hit = tr.goal[rows, a, mv] & ~stuck
        reached = tr.goal_safe[rows, a, mv] & ~stuck & ~achieved[idx]
        c = step_costs(game, t, nxt, reached, cost)
        c[achieved[idx]] = 0.0  # the objective is met: later periods cost nothing but a crash
        c[bad] = crash_cost
        go = idx[~stuck]
        states[go, t + 1] = nxt[~stuck]
        actions[go, t] = acts[~stuck]
        moves[go, t] = mv[~stuck]
        costs[go, t] = c[~stuck]
        goal[go, t + 1] = hit[~stuck]
        unsafe[go, t + 1] = bad[~stuck]
        length[go] += 1
        deadlock[idx[stuck]] = True
        achieved[idx[reached]] = True
        active[idx[stuck | bad | (reached & stop_at_goal)]] = False
    return Rollouts(states, actions, moves, unsafe, goal, costs, length, deadlock, guards)


# ------------------------------------------------------------------ policies
def uniform_policy(shield=None) -> Policy:
    """Uniform among the guard-allowed actions (and a PermissiveStrategy's permitted ones)."""
    index = layer_index(shield) if shield is not None else None

    def policy(q, t, allowed, rng):
        mask = allowed & shield_mask(shield, index, q, t) if shield is not None else allowed
        zeros = np.zeros(mask.shape)
        return K.choose(zeros, mask, True, 1.0, rng.random(len(q)), rng.random(len(q)))

    return policy


def shield_mask(shield, index: LayerIndex, q: np.ndarray, t: int) -> np.ndarray:
    """(n, A) the actions a PermissiveStrategy permits in states ``q`` at ``t`` (none for unknown states)."""
    n_actions = shield.allowed[0].shape[1] if shield.allowed else 0
    out = np.zeros((len(q), n_actions), dtype=bool)
    if t >= len(shield.allowed):
        return out
    i = index.lookup(t, q)
    ok = i >= 0
    out[ok] = shield.allowed[t][i[ok]]
    return out


def q_policy(qs: Callable[[np.ndarray, int], np.ndarray], minimize: bool, shield=None, eps: float = 0.0) -> Policy:
    """Best Q among allowed actions (ties uniform); with probability ``eps`` uniform among allowed."""
    index = layer_index(shield) if shield is not None else None

    def policy(q, t, allowed, rng):
        mask = allowed & shield_mask(shield, index, q, t) if shield is not None else allowed
        values = qs(q, t)  # no Q-value for any allowed action: all tie, uniform
        return K.choose(np.ascontiguousarray(values), mask, minimize, eps, rng.random(len(q)), rng.random(len(q)))

    return policy


def qtree_scores(qtree) -> Callable[[np.ndarray, int], np.ndarray]:
    """Q-values of a QTree whose observation is ``[t, *state]`` (the learner's layout)."""
    def qs(q, t):
        obs = np.concatenate([np.full((len(q), 1), float(t)), q.astype(float)], axis=1)
        out = qtree.predict_qs(obs)
        return np.where(np.isinf(out), np.nan, out)  # "inf" leaves: no sample, as unknown

    return qs


def strategy_policy(game, strategy) -> Policy:
    """The controller of :func:`simulate` for any supported strategy kind."""
    from ..strategy.qtree import QTree
    from .dp import OptimalStrategy
    from .fixpoint import PermissiveStrategy

    if strategy is None:
        return uniform_policy()
    if isinstance(strategy, PermissiveStrategy):
        return uniform_policy(strategy)
    if isinstance(strategy, OptimalStrategy):
        index = layer_index(strategy)

        def best(q, t, allowed, rng):
            if t >= len(strategy.best):
                return np.full(len(q), -1, dtype=np.int64)
            i = index.lookup(t, q)
            a = np.where(i >= 0, strategy.best[t][np.maximum(i, 0)], -1)
            ok = a >= 0
            ok[ok] = allowed[np.flatnonzero(ok), a[ok]]
            return np.where(ok, a, -1)

        return best
    if hasattr(strategy, "qtree") and hasattr(strategy, "shield"):  # a LearnedStrategy
        return q_policy(qtree_scores(strategy.qtree), strategy.minimize, strategy.shield)
    if isinstance(strategy, QTree):
        if strategy.n_features != 1 + game.dim:
            raise InputError(f"the QTree observes {strategy.n_features} values; this game's observation "
                             f"[t, state] has {1 + game.dim}")
        return q_policy(qtree_scores(strategy), strategy.minimize is not False)
    raise InputError(f"cannot simulate under a {type(strategy).__name__}")


# ------------------------------------------------------------------ the simulate query
@dataclass(frozen=True, eq=False)
class Simulation:
    """Runs of ``simulate [<=T; N]`` (see the module docstring)."""

    states: np.ndarray  # (N, T+1, D) int64 fixed point
    time_steps: np.ndarray  # (T+1,) scenario time steps of game times 0..T
    actions: np.ndarray  # (N, T) int, -1 after the end
    moves: np.ndarray  # (N, T) int, -1 after the end
    unsafe: np.ndarray  # (N, T+1) bool
    goal: np.ndarray  # (N, T+1) bool
    length: np.ndarray  # (N,) periods each run lasted
    deadlock: np.ndarray  # (N,) ended because the strategy permitted nothing
    labels: tuple[str, ...]
    action_names: tuple[str, ...]

    @property
    def runs(self) -> int:
        return int(self.states.shape[0])

    @property
    def violated(self) -> np.ndarray:
        """(N,) runs with an unsafe step."""
        return self.unsafe.any(axis=1)

    def to_text(self, labels: Optional[tuple[str, ...]] = None) -> str:
        """verifyta's ``simulate`` output: ``name:`` then ``[i]: (t,v) ...`` per run, per expression."""
        names = tuple(labels) if labels is not None else self.labels
        if len(names) != self.states.shape[2]:
            raise InputError(f"{len(names)} labels for {self.states.shape[2]} state values")
        lines = []
        for j, name in enumerate(names):
            lines.append(f"{name}:")
            for i in range(self.runs):
                pts = " ".join(f"({t},{int(self.states[i, t, j])})" for t in range(int(self.length[i]) + 1))
                lines.append(f"[{i}]: {pts}")
        return "\n".join(lines) + "\n"


_RUN = re.compile(r"^\[(\d+)\]:(.*)$")
_POINT = re.compile(r"\(([-+0-9.eE]+),([-+0-9.eE]+)\)")


def parse_simulation_text(text: str) -> dict[str, list[list[tuple[float, float]]]]:
    """verifyta-style ``simulate`` output -> {expression: [run 0 points, run 1 points, ...]}."""
    out: dict[str, list[list[tuple[float, float]]]] = {}
    current: Optional[str] = None
    for raw in text.splitlines():
        line = raw.strip()
        m = _RUN.match(line)
        if m and current is not None:
            pts = [(float(a), float(b)) for a, b in _POINT.findall(m.group(2))]
            runs = out[current]
            while len(runs) <= int(m.group(1)):
                runs.append([])
            runs[int(m.group(1))] = pts
        elif line.endswith(":") and not m:
            current = line[:-1]
            out[current] = []
    return out


#: the most state values (runs x (periods + 1) x state variables) one simulate query may store: 400 MB.
MAX_SIMULATED_VALUES = 50_000_000


def simulate(game, strategy=None, runs: int = 1, steps: Optional[int] = None, seed: int = 0,
             deadline=None) -> Simulation:
    """``runs`` runs of at most ``steps`` periods (default: the horizon) under ``strategy`` (``deadline``:
    consulted before every period, TimeLimitReached past it)."""
    steps = game.horizon if steps is None else int(steps)
    if runs < 1:
        raise InputError(f"simulate needs at least one run, got {runs}")
    if not 0 <= steps <= game.horizon:
        raise InputError(f"simulate bound {steps} is outside 0..{game.horizon} (the game's horizon)")
    values = int(runs) * (steps + 1) * max(1, int(game.dim))
    if values > MAX_SIMULATED_VALUES:
        raise InputError(f"simulate: {runs} runs of {steps} periods would store {values:.3g} state values "
                         f"(at most {MAX_SIMULATED_VALUES:.0e}); ask for fewer runs")
    r = rollout(game, strategy_policy(game, strategy), int(runs), steps, np.random.default_rng(seed),
                deadline=deadline)
    time_step = getattr(game, "time_step", lambda t: t)
    labels = tuple(getattr(game, "state_labels", tuple(f"q{i}" for i in range(game.dim))))
    return Simulation(r.states, np.array([time_step(t) for t in range(steps + 1)], dtype=np.int64), r.actions,
                      r.moves, r.unsafe, r.goal, r.length, r.deadlock, labels, tuple(game.action_names))
