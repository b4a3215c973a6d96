"""``minE/maxE(cost)[<=H] {t}->{state}: <> goal [under S]``: learning a QTree strategy by simulation.

UPPAAL Stratego's method ("Teaching Stratego to Play Ball", Jaeger et al.):
online partition refinement of the continuous observation, one refinement
tree per discrete key and per action, running cost statistics in every leaf.

Semantics (the choices this implementation makes):

* **Observation.** The discrete key (UPPAAL's ``statevars``) is the layer
  index ``t`` (game time in periods, ``0..H-1``); the continuous part (the
  ``pointvars``) is the whole fixed-point state: the ego's integers and, with
  nondeterministic opponents, their arc length and speed (``game.state_labels``).
  An observation row is ``[t, *state]``.
* **Costs** are engine/dp.py's, so learned and exact values are comparable:
  ``distance`` = distance to the goal (m) after the period times the period,
  0 in the period the goal is reached; ``time``; or ``cost(game, t+1, states)``.
  A crash (an unsafe transition) ends the run and costs ``crash_cost``
  (default 1e6 as in the DP, negated for ``maxE``), even where the goal holds
  in the same period.  Runs go on after the goal up to the horizon, at no
  cost but a crash: so the strategy also learns to stay safe after the goal,
  which ``A[] safe under S`` checks (the DP stops at the goal; where nothing
  can crash after it the values agree).  UPPAAL learns only from runs that
  reach the goal; ``goal_only=True`` does that too.
* **Opponents** pick their moves uniformly (UPPAAL's uniform uncontrollable
  choice, the DP's expectation).
* **Learning.** Each iteration simulates batches of runs (all at once, through
  the game's batch kernels) until ``good_runs`` reached the goal safely or
  ``total_runs`` were simulated; the first iteration (and the first after a
  reset) explores uniformly, later ones are epsilon-greedy.  The cost-to-go of
  every visited (t, state, action) updates the leaf of that state in the tree
  of (t, action); leaf statistics decay by ``memory`` per iteration, so older
  policies fade.  The target is the lambda-return
  ``c_t + (1 - trace) V(s_t+1) + trace G_t+1``: ``trace = 1`` is the plain
  Monte-Carlo return of the run, the default 0.5 also bootstraps on the best
  Q-value of the next state (the layers are updated from the last one back).
  A leaf with ``2 * runs_per_state`` samples places ``candidates`` splits per
  dimension (evenly inside the range it has seen); it splits where the two
  halves' mean costs differ by a Welch t above ``split_t``, each half with
  ``runs_per_state`` samples.  After each iteration ``eval_runs`` greedy runs
  score the strategy (mean cost, on the same random draws every iteration);
  the best one is kept (ties: the newer); after ``reset_no_better`` iterations
  without improvement the learner returns to the best one (at most
  ``max_reset_learning`` times, then it stops).
* **Choice.** The strategy picks the least (``minE``) or greatest (``maxE``)
  Q-value among the actions the guards, and the shield, allow; ties are all
  chosen (simulation picks one uniformly; verification plays all).  A leaf
  without samples has Q ``inf`` (``-inf`` for ``maxE``): unknown, never
  preferred; when no allowed action has a value, all of them tie.
* **Shield.** Under a PermissiveStrategy only the actions it permits are
  played; its states are those of an explored graph, so shielded runs stay
  inside it.  The saved QTree holds the Q-values only (as UPPAAL's
  ``saveStrategy``); :class:`LearnedStrategy` keeps the shield for choosing.
* Deterministic for a given seed (numpy Generators seeded from it, no global state).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable, Optional, Union

import numpy as np

from .._signals import INTERRUPTS, is_interrupt
from ..errors import InputError
from ..strategy.io import format_key, save_strategy
from ..strategy.qtree import QTree
from . import _learn_kernels as K
from .deadline import TimeLimitReached
from .explore import GameGraph, Limits
from .fixpoint import PermissiveStrategy
from .simulate import CRASH_COST, Rollouts, layer_index, q_policy, qtree_scores, rollout, shield_mask

Objective = Union[str, Callable]


@dataclass(frozen=True)
class LearningOptions:
    """verifyta's learning parameters (``--good-runs`` ...) plus this learner's own."""

    good_runs: int = 200  # an iteration stops simulating once this many runs reached the goal ...
    total_runs: int = 500  # ... or this many runs were simulated
    runs_per_state: int = 10  # samples each half of a candidate split needs before the split test
    eval_runs: int = 100  # greedy runs scoring each iteration's strategy (the same random draws each time)
    max_iterations: int = 30
    reset_no_better: int = 5  # iterations without improvement before returning to the best strategy
    max_reset_learning: int = 3  # resets before learning stops
    seed: int = 0
    progress: bool = False
    epsilon: float = 0.15  # exploration after the first iteration
    memory: float = 0.5  # leaf statistics decay per iteration (0: only the last iteration, 1: all)
    split_t: float = 2.5  # Welch t above which a leaf splits
    crash_cost: float = CRASH_COST
    goal_only: bool = False  # learn only from goal-reaching runs (UPPAAL's rule)
    trace: float = 0.5  # lambda of the returns: 1 = Monte-Carlo, 0 = one-step bootstrap on the forest
    candidates: int = 3  # candidate splits per dimension in each leaf
    max_nodes: int = 200_000

    def validate(self) -> "LearningOptions":
        for name in ("good_runs", "total_runs", "runs_per_state", "eval_runs", "max_iterations", "candidates"):
            if int(getattr(self, name)) < 1:
                raise InputError(f"learning option {name} must be at least 1, got {getattr(self, name)}")
        for name in ("reset_no_better", "max_reset_learning"):
            if int(getattr(self, name)) < 0:
                raise InputError(f"learning option {name} must not be negative, got {getattr(self, name)}")
        if not all(0.0 <= v <= 1.0 for v in (self.epsilon, self.memory, self.trace)):
            raise InputError("learning options epsilon, memory and trace must lie in [0, 1]")
        if self.split_t <= 0 or self.crash_cost < 0:
            raise InputError("learning option split_t must be positive and crash_cost non-negative")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or \
                not 0 <= int(self.seed) < 2 ** 63:
            raise InputError(f"learning option seed must be an integer in [0, 2^63), got {self.seed!r}")
        return self

    def scaled(self, factor: float) -> "LearningOptions":
        """More runs per iteration (verified learning's next round)."""
        return replace(self, good_runs=max(1, int(round(self.good_runs * factor))),
                       total_runs=max(1, int(round(self.total_runs * factor))))


@dataclass(frozen=True)
class LearningStats:
    runs: int  # simulated learning runs
    good_runs: int  # of which reached the goal
    eval_runs: int
    iterations: int
    resets: int
    seconds: float
    leaves: int
    best_score: float  # mean cost (reward) of the kept strategy's evaluation runs
    best_iteration: int
    stopped_by: Optional[str] = None
    history: tuple[float, ...] = field(default_factory=tuple)  # evaluation score per iteration

    def to_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}


@dataclass(frozen=True, eq=False)
class LearnedStrategy:
    """A learned QTree, how it chooses (``minimize``, ``shield``) and how it was learned."""

    qtree: QTree
    minimize: bool
    shield: Optional[PermissiveStrategy]
    objective: str
    options: LearningOptions
    stats: LearningStats

    def to_dict(self) -> dict:
        """The UPPAAL strategy JSON document (``state->regressor``)."""
        return self.qtree.to_dict()

    def save(self, path: Union[str, Path]) -> None:
        save_strategy(self.qtree.to_dict(), path)

    def q_values(self, q: np.ndarray, t: int) -> np.ndarray:
        """(n, A) Q-values of states ``q`` at ``t`` (NaN: no sample)."""
        return qtree_scores(self.qtree)(np.atleast_2d(np.asarray(q, dtype=np.int64)), t)

    def allowed_masks(self, graph: GameGraph) -> list[np.ndarray]:
        """Per layer of ``graph``, (N_t, A): the actions the strategy chooses (all on ties), for verification."""
        from .verify import qtree_masks

        return qtree_masks(graph, self.qtree, shield=self.shield, minimize=self.minimize)


class _Forest:
    """The refinement trees of all (t, action) pairs, as flat growing arrays."""

    def __init__(self, n_keys: int, n_actions: int, dim: int, candidates: int):
        self.n_keys, self.n_actions, self.dim, self.nc = n_keys, n_actions, dim, candidates
        self.roots = np.arange(n_keys * n_actions, dtype=np.int64).reshape(n_keys, n_actions)
        self.n = n_keys * n_actions
        self._alloc(max(1024, 2 * self.n))

    def _alloc(self, cap: int) -> None:
        d = self.dim
        self.feature = np.full(cap, -1, dtype=np.int64)
        self.threshold = np.zeros(cap)
        self.left = np.full(cap, -1, dtype=np.int64)
        self.right = np.full(cap, -1, dtype=np.int64)
        self.stat = np.zeros((cap, 3))
        self.rmin = np.full((cap, d), np.inf)
        self.rmax = np.full((cap, d), -np.inf)
        self.has_cand = np.zeros(cap, dtype=np.bool_)
        self.cand = np.full((cap, d, self.nc), np.nan)
        self.cstat = np.zeros((cap, d, self.nc, 2, 3))

    _ARRAYS = ("feature", "threshold", "left", "right", "stat", "rmin", "rmax", "has_cand", "cand", "cstat")

    def ensure(self, cap: int) -> None:
        old = len(self.feature)
        if cap <= old:
            return
        saved = {name: getattr(self, name) for name in self._ARRAYS}
        self._alloc(max(cap, 2 * old))
        for name, arr in saved.items():
            getattr(self, name)[:old] = arr

    def copy(self) -> "_Forest":
        f = object.__new__(_Forest)
        f.n_keys, f.n_actions, f.dim, f.nc, f.n = self.n_keys, self.n_actions, self.dim, self.nc, self.n
        f.roots = self.roots.copy()
        for name in self._ARRAYS:
            setattr(f, name, getattr(self, name).copy())
        return f

    def q(self, q: np.ndarray, t: int) -> np.ndarray:
        key = np.full(len(q), t, dtype=np.int64)
        return K.q_table(self.roots, key, np.ascontiguousarray(q, dtype=np.float64), self.feature, self.threshold,
                         self.left, self.right, self.stat)

    def add(self, t: np.ndarray, a: np.ndarray, x: np.ndarray, g: np.ndarray) -> None:
        tree = (t * self.n_actions + a).astype(np.int64)
        x = np.ascontiguousarray(x, dtype=np.float64)
        leaf = K.descend(self.roots.ravel(), tree, x, self.feature, self.threshold, self.left, self.right)
        K.accumulate(leaf, x, np.ascontiguousarray(g, dtype=np.float64), self.stat, self.rmin, self.rmax,
                     self.has_cand, self.cand, self.cstat)

    def decay(self, factor: float) -> None:
        n = self.n
        self.stat[:n, 0] *= factor
        self.stat[:n, 2] *= factor
        self.cstat[:n, ..., 0] *= factor
        self.cstat[:n, ..., 2] *= factor

    def refine(self, min_side: float, t_crit: float, max_nodes: int) -> None:
        self.ensure(2 * self.n + 2)
        self.n = int(K.refine(self.n, self.feature, self.threshold, self.left, self.right, self.stat, self.rmin,
                              self.rmax, self.has_cand, self.cand, self.cstat, float(min_side), float(t_crit),
                              int(max_nodes)))

    @property
    def leaves(self) -> int:
        return int((self.feature[:self.n] < 0).sum())

    def tree_json(self, node: int, unknown: str):
        if self.feature[node] < 0:
            return float(self.stat[node, 1]) if self.stat[node, 0] > 0 else unknown
        return {"var": int(self.feature[node]), "bound": float(self.threshold[node]),
                "low": self.tree_json(int(self.left[node]), unknown),
                "high": self.tree_json(int(self.right[node]), unknown)}

    def to_doc(self, action_names, labels, minimize: bool) -> dict:
        unknown = "inf" if minimize else "-inf"
        regressors = {}
        for t in range(self.n_keys):
            trees = {str(a): self.tree_json(int(self.roots[t, a]), unknown) for a in range(self.n_actions)}
            regressors[format_key((t,))] = {"type": "act->point->val", "representation": "simpletree",
                                            "minimize": 1 if minimize else 0, "regressor": trees}
        return {"version": 1.0, "type": "state->regressor", "representation": "map",
                "actions": {str(a): str(name) for a, name in enumerate(action_names)},
                "statevars": ["t"], "pointvars": list(labels), "locationnames": {}, "regressors": regressors}


def _objective_name(objective: Objective) -> str:
    if callable(objective):
        return getattr(objective, "__name__", "cost")
    if objective not in ("distance", "time"):
        raise InputError(f"unknown learning objective {objective!r} (use 'distance', 'time' or a function)")
    return objective


def _check_shield(game, shield: Optional[PermissiveStrategy]) -> None:
    if shield is None:
        return
    if len(shield.allowed) < game.horizon:
        raise InputError(f"the shield covers {len(shield.allowed)} periods, the game {game.horizon}")
    q0 = np.asarray(game.initial_state(), dtype=np.int64)
    if not len(shield.allowed_actions(q0, 0)):
        raise InputError(f"the shield {shield.name!r} permits no action in the initial state")


def _total_cost(cost: np.ndarray) -> np.ndarray:
    return np.nansum(cost, axis=1)


def _update(forest: _Forest, r: Rollouts, keep: np.ndarray, trace: float, minimize: bool, shield, index,
            deadline=None) -> None:
    """Add a batch of runs to the forest, layer by layer from the last: the target of (t, state, action) is
    the lambda-return ``c_t + (1 - trace) V(s_t+1) + trace G_t+1``, where ``V`` is the best Q-value of the
    next state under the forest just updated with layer t + 1 (``trace = 1``: the Monte-Carlo return)."""
    runs, h = r.actions.shape
    cost = np.nan_to_num(r.cost, nan=0.0)
    g_next = np.zeros(runs)
    for t in range(h - 1, -1, -1):
        if deadline is not None:
            deadline.check("learning", h - 1 - t)
        alive = r.length > t
        cont = r.length > t + 1  # the run took another step from s_t+1
        g = cost[:, t].copy()
        if t + 1 < h and cont.any():
            later = g_next[cont]
            if trace < 1.0:
                nxt = r.states[cont, t + 1]
                mask = r.allowed[cont, t + 1]
                if shield is not None:
                    mask = mask & shield_mask(shield, index, nxt, t + 1)
                q = np.where(mask, forest.q(nxt, t + 1), np.nan)
                known = ~np.isnan(q).all(axis=1)
                v = np.full(len(q), np.nan)
                if known.any():
                    v[known] = np.nanmin(q[known], axis=1) if minimize else np.nanmax(q[known], axis=1)
                later = np.where(known, (1.0 - trace) * v + trace * later, later)
            g[cont] += later
        g_next = np.where(alive, g, 0.0)
        sel = np.flatnonzero(alive & keep)
        if len(sel):
            forest.add(np.full(len(sel), t, dtype=np.int64), r.actions[sel, t], r.states[sel, t], g[sel])


def learn(game, objective: Objective = "distance", minimize: bool = True, shield: Optional[PermissiveStrategy] = None,
          options: Optional[LearningOptions] = None, limits: Optional[Limits] = None) -> LearnedStrategy:
    """Learn a QTree strategy for ``minE/maxE(objective)[<=H]: <> goal [under shield]`` (module docstring)."""
    opts = (options or LearningOptions()).validate()
    limits = limits or Limits()
    name = _objective_name(objective)
    _check_shield(game, shield)
    start = time.perf_counter()
    deadline = limits.until(start)
    rng = np.random.default_rng(opts.seed)
    h, n_actions, dim = game.horizon, game.n_actions, game.dim
    labels = tuple(getattr(game, "state_labels", tuple(f"q{i}" for i in range(dim))))
    crash = opts.crash_cost if minimize else -opts.crash_cost
    forest = _Forest(h, n_actions, dim, opts.candidates)
    best, best_score, best_it = forest.copy(), None, -1
    runs = good = evals = resets = no_better = 0
    history: list[float] = []
    stopped = None
    explore_fully = True
    index = layer_index(shield) if shield is not None else None
    bar = None
    if opts.progress or limits.progress:
        from tqdm import tqdm

        bar = tqdm(total=opts.max_iterations, desc="learn", unit="it", leave=False)
    it = 0
    try:
        for it in range(opts.max_iterations):
            policy = q_policy(forest.q, minimize, shield, 1.0 if explore_fully else opts.epsilon)
            explore_fully = False
            done = good_now = 0
            forest.decay(opts.memory)
            while done < opts.total_runs and good_now < opts.good_runs:
                batch = min(opts.total_runs - done, max(opts.good_runs - good_now, 32))
                r = rollout(game, policy, batch, h, rng, objective, crash, deadline=deadline)
                reached = r.goal.any(axis=1) & ~r.unsafe.any(axis=1)  # good runs
                keep = reached if opts.goal_only else np.ones(batch, dtype=bool)
                _update(forest, r, keep, opts.trace, minimize, shield, index, deadline)
                done += batch
                good_now += int(reached.sum())
            runs += done
            good += good_now
            forest.refine(opts.runs_per_state, opts.split_t, opts.max_nodes)
            # common random numbers: every iteration is scored on the same opponent moves and tie draws
            ev = rollout(game, q_policy(forest.q, minimize, shield, 0.0), opts.eval_runs, h,
                         np.random.default_rng([opts.seed, 1]), objective, crash, deadline=deadline)
            evals += opts.eval_runs
            score = float(_total_cost(ev.cost).mean())
            history.append(score)
            if best_score is None or (score <= best_score if minimize else score >= best_score):  # ties: newer
                best, best_score, best_it, no_better = forest.copy(), score, it, 0
            else:
                no_better += 1
            if bar is not None:
                bar.update(1)
                bar.set_postfix(score=f"{score:.4g}", best=f"{best_score:.4g}", leaves=forest.leaves, runs=runs)
            if no_better >= max(opts.reset_no_better, 1) and it + 1 < opts.max_iterations:
                resets += 1
                if resets > opts.max_reset_learning:
                    break
                forest, no_better = best.copy(), 0
            if deadline.expired():
                stopped = "time limit"
                break
    except TimeLimitReached:  # inside an iteration's runs: the best strategy so far is kept
        stopped = "time limit"
    except INTERRUPTS as interrupt:
        if not is_interrupt(interrupt):
            raise
        stopped = "interrupt"
    finally:
        if bar is not None:
            bar.close()
    doc = best.to_doc(tuple(game.action_names), labels, minimize)
    stats = LearningStats(runs, good, evals, it + 1, resets, time.perf_counter() - start, best.leaves,
                          float("nan") if best_score is None else best_score, best_it, stopped, tuple(history))
    return LearnedStrategy(QTree.from_dict(doc), minimize, shield, name, opts, stats)
