"""Run UPPAAL query text against the embedded engine: ``Model(game).query(text) -> QueryResult``.

Supported (``p``, ``q`` are any state properties of ``query.expressions``):

* ``E[] p``, ``E<> p``, ``E[ p U q ]`` (some run), optionally ``under S``;
* ``A[] p``, ``A<> p``, ``A[ p U q ]`` (every run: every allowed action, every opponent move), or
  ``under S`` (every action S permits);
* ``control: A[] p``, ``control: A<> p``, ``control: A[ p U q ]`` [``under S``] — winning sets and
  permissive strategies (stored with ``strategy NAME =``);
* ``minE/maxE(cost)[<=T] {..}->{..}: <> q [under S]`` — exact DP by default (the observation braces
  are accepted; the DP uses the full state), or, with ``Model(game, learning=LearningOptions(...))``,
  UPPAAL Stratego-style learning of a QTree (``engine.learn``; ``<> goal()`` only) whose reported
  ``value`` is the exact expected cost of the learned choices on the explored game.  Costs: ``D``
  (the paper's distance to goal), ``time``, ``reward`` (the negated distance, for ``maxE``).  A finite
  optimum is "satisfied" with its ``value``;
* ``simulate [<=T; N] {exprs} [under S]`` — N sampled runs of T periods (``engine.simulate``), the
  expressions' values in ``QueryResult.trace`` and a verifyta-like text; ``E[<=T; N] (max: e)`` /
  ``(min: e)`` — the mean over those runs of the max (min) of ``e`` along each run, as ``value``;
* ``saveStrategy("file", S)`` and ``strategy S = loadStrategy("file")`` — JSON permissive trees
  (``strategy.PermissiveTree``), exact on the explored states; a learned strategy is saved as UPPAAL's
  QTree JSON (``state->regressor``) and such a file loads back (argmin/argmax, ties all chosen); a loaded
  strategy works with ``under``.

``MAXT`` is the game's horizon everywhere (``[<=MAXT]``, ``simulate [<=MAXT; N]``).

**What a state property means in time.**  The built-in safety ``!collide() && !offroad()`` and the
goal ``goal()`` (also the paper's ``dStateEgo.detection.*`` names) keep the engine's exact semantics:
they are checked at *every scenario time step inside a period*, and an unsafe transition is a crash
that ends the run (its successor is not stored).  Any other property — including ``x > 10 && !goal()``
or ``!collide()`` alone — is evaluated on the *stored states at period boundaries* (game time
``t = 0..H``, the initial state included).  A crash still ends the run: it falsifies ``[]`` and ``U``,
and a ``<>`` target not reached before it is missed.  A state with no allowed action (a deadlock)
before the horizon fails ``[]`` and ``<>``.
"""
from __future__ import annotations

import dataclasses
import json
import math
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional, Union

import numpy as np

from ..engine.deadline import Deadline, TimeLimitReached
from ..engine.dp import OptimalStrategy, optimize
from ..engine.explore import DISALLOWED, GameGraph, Limits, explore
from ..engine.fixpoint import INCONCLUSIVE, NOT_SATISFIED, SATISFIED, PermissiveStrategy, solve
from ..engine.verify import verify_under
from ..uppaal.lang import formula as A
from ..errors import InputError
from .errors import UnsupportedQuery
from .expressions import CompiledExpr, builtin_property, compile_expression, unparse
from ..uppaal.lang.query import parse_query, parse_query_file

Strategy = Union[PermissiveStrategy, OptimalStrategy, "LearnedStrategy"]

__all__ = ["Model", "QueryResult", "UnsupportedQuery", "classify", "compile_seconds"]


@dataclass(frozen=True)
class QueryResult:
    """The answer to one query.

    ``time_s``: wall-clock seconds of the query (the first engine query also explores the game graph;
    its notes say so).  ``compile_s``: seconds spent inside numba's compiler lock during the query —
    JIT compilation or loading cached machine code of the kernels it used; 0.0 when they were loaded
    already.  ``verdict``: "satisfied", "not satisfied" or "inconclusive".
    """

    query: str
    verdict: str
    time_s: float
    states: int
    compile_s: float = 0.0
    strategy: Optional[str] = None  # the name under which a strategy was stored
    value: Optional[float] = None  # optimal expected cost / reward
    notes: tuple[str, ...] = ()
    trace: Optional[dict] = None  # simulate: expressions, time (s), values (E, N, T+1), ...

    @property
    def seconds(self) -> float:  # backwards-compatible name of time_s
        return self.time_s

    def to_dict(self) -> dict:
        """JSON-ready: arrays become lists."""
        d = {"query": self.query, "verdict": self.verdict, "time_s": round(self.time_s, 6),
             "compile_s": round(self.compile_s, 6), "states": self.states, "strategy": self.strategy,
             "value": self.value, "notes": list(self.notes)}
        if self.trace is not None:
            d["trace"] = _jsonable(self.trace)
        return d


def _jsonable(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    return v


@contextmanager
def compile_seconds():
    """Measure the time spent holding numba's compiler lock (compiling or loading cached kernels).

    Yields a one-element list that holds the seconds once the block ends.
    """
    out = [0.0]
    try:
        from numba.core import event as ev
    except ImportError:  # pragma: no cover - numba is a dependency
        yield out
        return
    listener = ev.TimingListener()
    with ev.install_listener("numba:compiler_lock", listener):
        yield out
    out[0] = listener.duration if listener.done else 0.0


def classify(e: A.Expr) -> str:
    """'safe' or 'goal' for the built-in properties; UnsupportedQuery otherwise (kept for compatibility)."""
    kind = builtin_property(e)
    if kind is None:
        raise UnsupportedQuery(f"{unparse(e)!r} is not a built-in property (!collide() && !offroad(), goal())")
    return kind


@dataclass(eq=False)
class Model:
    """A game and the strategies that queries have stored on it (by name, as in verifyta)."""

    game: object
    limits: Limits = field(default_factory=Limits)
    strategies: dict[str, Strategy] = field(default_factory=dict)
    directory: Optional[Path] = None  # relative paths of save/loadStrategy (default: the working directory)
    seed: int = 0  # of simulate
    learning: Optional[object] = None  # engine.learn.LearningOptions: minE/maxE learn instead of the exact DP
    _graph: Optional[GameGraph] = None
    _learned_masks: dict = field(default_factory=dict)
    #: the running query's deadline: ``limits.time_limit`` from its start, or ``limits.deadline`` if earlier
    deadline: Optional[Deadline] = None
    #: names of strategies whose defining query was inconclusive (queries under them are inconclusive too)
    _unfinished: set = field(default_factory=set)

    def __post_init__(self):
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or \
                not 0 <= int(self.seed) < 2 ** 63:
            raise InputError(f"the seed of simulate must be an integer in [0, 2^63), got {self.seed!r}")

    @property
    def graph(self) -> GameGraph:
        if self._graph is None:
            self._graph = explore(self.game, self.limits)
        return self._graph

    def query(self, text: str) -> QueryResult:
        return self.run(parse_query(text))

    def query_file(self, text: str) -> list[QueryResult]:
        return [self.run(q) for q in parse_query_file(text).queries]

    def run(self, q: A.Query) -> QueryResult:
        start = time.perf_counter()
        explored = self._graph is not None
        self.deadline = self.limits.until(start)
        with compile_seconds() as compiled:
            try:
                res = self._run(q)
            except TimeLimitReached as stop:  # inside a fixpoint, the DP, learning, simulation, evaluation
                if self._graph is not None:
                    self._graph.stats.stopped_by = "time limit"
                res = self._result(q, INCONCLUSIVE, notes=(f"{stop}",))
            except _Unfinished as why:
                res = self._result(q, INCONCLUSIVE, notes=(str(why),))
        if q.name and res.verdict == INCONCLUSIVE:
            self._unfinished.add(q.name)
            self.strategies.pop(q.name, None)
        elif q.name:
            self._unfinished.discard(q.name)
        notes = res.notes
        if not explored and self._graph is not None:
            notes = notes + (f"includes exploring the game: {self._graph.stats.states} states in "
                             f"{self._graph.stats.seconds.get('explore', 0.0):.3f} s",)
        return dataclasses.replace(res, time_s=time.perf_counter() - start, compile_s=compiled[0], notes=notes)

    # ------------------------------------------------------------------ dispatch
    def _run(self, q: A.Query) -> QueryResult:
        f = q.formula
        if isinstance(f, A.SaveStrategy):
            return self._save(q, f)
        if isinstance(f, A.LoadStrategy):
            return self._load(q, f)
        if isinstance(f, A.Simulate):
            return self._simulate(q, f)
        if isinstance(f, A.Estimate):
            from .simulation import run_estimate

            return run_estimate(self, q, f, self._strategy(q.under) if q.under else None)
        under = self._strategy(q.under) if q.under else None
        self._check_expressions(f)  # name errors before the (possibly long) exploration
        graph = self.graph
        if not graph.complete:
            return self._result(q, INCONCLUSIVE, notes=(f"exploration stopped by {graph.stats.stopped_by}",))
        if isinstance(f, A.Control):
            return self._control(q, f.formula, under)
        if isinstance(f, A.PathFormula):
            return self._verify(q, f, under)
        if isinstance(f, A.Optimize):
            return self._optimize(q, f, under)
        raise UnsupportedQuery(f"{q.kind} queries are not supported by the engine")

    def _result(self, q: A.Query, verdict: str, **kw) -> QueryResult:
        states = self._graph.stats.states if self._graph is not None else 0
        return QueryResult(q.text, verdict, 0.0, states, **kw)

    # ----------------------------------------------------------- properties
    def compile(self, e: A.Expr, text: str = "") -> CompiledExpr:
        """Compile a query expression for this model's game (see ``query.expressions``)."""
        return compile_expression(e, self.game, text)

    def _check_expressions(self, f: A.Formula) -> None:
        """Compile every state property and bound of ``f`` (UnsupportedQuery on unknown names)."""
        if isinstance(f, A.Control):
            f = f.formula
        if isinstance(f, A.PathFormula):
            exprs = [f.body] + ([f.until] if f.until is not None else [])
        elif isinstance(f, A.Optimize):
            _cost(f.objective, f.minimize)
            exprs = [f.goal, f.bound]
        else:
            exprs = []
        for e in exprs:
            if builtin_property(e) is None:
                self.compile(e)

    def _masks(self, e: A.Expr) -> list[np.ndarray]:
        return self.compile(e).layer_masks(self.graph.layers, self.deadline)

    def _invariant(self, e: A.Expr) -> Optional[list[np.ndarray]]:
        """None for the built-in safety (exact intra-period checks), else the layer masks of ``e``."""
        return None if builtin_property(e) == "safe" else self._masks(e)

    def _target(self, e: A.Expr) -> Optional[list[np.ndarray]]:
        """None for the built-in goal (exact intra-period checks), else the layer masks of ``e``."""
        return None if builtin_property(e) == "goal" else self._masks(e)

    # -------------------------------------------------------------- queries
    def _control(self, q: A.Query, p: A.PathFormula, under: Optional[Strategy]) -> QueryResult:
        if p.quantifier != "A":
            raise UnsupportedQuery("control: takes an A[] / A<> / A[ U ] formula")
        graph = self.graph
        if p.operator == "[]":
            res = solve(graph, "A[] safe", under=self._permissive(under), name=q.name or "",
                        invariant=self._invariant(p.body), deadline=self.deadline)
        elif p.operator == "<>":
            res = solve(graph, "A<> goal", under=self._permissive(under), name=q.name or "", target=self._target(p.body),
                        deadline=self.deadline)
        else:
            res = solve(graph, "A[ safe U goal ]", under=self._permissive(under), name=q.name or "",
                        invariant=self._invariant(p.body), target=self._target(p.until), deadline=self.deadline)
        if q.name and res.strategy is not None:
            res.strategy.objective = unparse_formula(p)
            self.strategies[q.name] = res.strategy
        return self._result(q, res.verdict, strategy=q.name)

    def _verify(self, q: A.Query, p: A.PathFormula, under: Optional[Strategy]) -> QueryResult:
        graph = self.graph
        inv = tgt = None
        if p.operator == "[]":
            objective, inv = "[] safe", self._invariant(p.body)
        elif p.operator == "<>":
            objective, tgt = "<> goal", self._target(p.body)
        else:
            objective, inv, tgt = "<> goal", self._invariant(p.body), self._target(p.until)
            if tgt is None and p.quantifier == "A":
                tgt = self._masks(p.until)  # verify_under has no goal-before-crash flags: use the boundaries
        if p.quantifier == "E":  # some run: exists a (permitted) action, exists a move
            res = solve(graph, "E" + objective, under=self._permissive(under), invariant=inv, target=tgt,
                        deadline=self.deadline)
            return self._result(q, res.verdict)
        allowed = self._permissive(under).allowed if under is not None else _all_actions(graph)
        res = verify_under(graph, allowed, "A" + objective, invariant=inv, target=tgt, deadline=self.deadline)
        notes = ()
        if res.counterexample:
            notes = (f"counterexample: {len(res.counterexample)} step(s) from the initial state",)
        return self._result(q, res.verdict, notes=notes)

    def _optimize(self, q: A.Query, f: A.Optimize, under: Optional[Strategy]) -> QueryResult:
        graph = self.graph
        cost = _cost(f.objective, f.minimize)
        notes: list[str] = []
        bound = self.compile(f.bound).value()
        if bound != self.game.horizon:
            notes.append(f"the bound {bound:g} differs from the game's horizon {self.game.horizon}: "
                         "the DP runs to the horizon (build the game with --horizon to change it)")
        target = self._target(f.goal)
        dp_graph = graph if target is None else _with_target(graph, target)
        minimize = f.minimize or cost == "distance"
        shield = self._permissive(under)
        if self.learning is not None:
            if target is not None:
                raise UnsupportedQuery("learning (--learn) optimises towards <> goal() only")
            strategy, notes_learned = self._learn(q, cost, minimize, shield)
            notes += notes_learned
            # the exact expected cost of the learned choices (ties: the best of them), on the explored game
            chosen = self._permissive(strategy)
            exact = optimize(dp_graph, cost, minimize=minimize, under=chosen, name=q.name or "learned",
                             deadline=self.deadline)
            value = exact.value if f.minimize or cost != "distance" else -exact.value
        else:
            strategy = optimize(dp_graph, cost, minimize=minimize, under=shield, name=q.name or "optimal",
                                deadline=self.deadline)
            value = strategy.value if f.minimize or cost != "distance" else -strategy.value
        if q.name:
            self.strategies[q.name] = strategy
        verdict = SATISFIED
        if not graph.root_safe:
            verdict = NOT_SATISFIED
            notes.append("the initial state is already unsafe (collide() or offroad()): there is no run to optimise")
        elif not math.isfinite(value):
            verdict = NOT_SATISFIED
            notes.append("no permitted action in the initial state")
        elif abs(value) >= 1e6:
            notes.append("some runs crash (each crash costs 1e6)")
        return self._result(q, verdict, strategy=q.name, value=value, notes=tuple(notes))

    def _learn(self, q: A.Query, cost: str, minimize: bool, shield: Optional[PermissiveStrategy]):
        from ..engine.learn import learn

        limits = dataclasses.replace(self.limits, deadline=self.deadline.at) if self.deadline else self.limits
        learned = learn(self.game, objective=cost, minimize=minimize, shield=shield, options=self.learning,
                        limits=limits)
        st = learned.stats
        notes = [f"learned a QTree: {st.runs} runs, {st.iterations} iterations, {st.leaves} leaves, "
                 f"{st.seconds:.2f} s (seed {learned.options.seed})"
                 + (f"; stopped by {st.stopped_by}" if st.stopped_by else "")]
        return learned, notes

    # ----------------------------------------------------------- strategies
    def _permissive(self, s: Optional[Strategy]) -> Optional[PermissiveStrategy]:
        """Any stored strategy as per-layer allowed masks over this model's graph."""
        from ..engine.learn import LearnedStrategy

        if isinstance(s, LearnedStrategy):
            key = id(s)
            if key not in self._learned_masks:
                graph = self.graph
                self._learned_masks[key] = (s, PermissiveStrategy(
                    "learned", s.objective, graph.layers, s.allowed_masks(graph), tuple(self.game.action_names)))
            return self._learned_masks[key][1]
        return _permissive(s)

    def _strategy(self, name: str) -> Strategy:
        if name in self._unfinished:
            raise _Unfinished(f"strategy {name} is unknown: the query that defines it was inconclusive")
        if name not in self.strategies:
            known = ", ".join(self.strategies) or "none"
            raise UnsupportedQuery(f"unknown strategy {name!r} (stored so far: {known})")
        return self.strategies[name]

    def _path(self, text: str) -> Path:
        p = Path(text)
        return p if p.is_absolute() or self.directory is None else Path(self.directory) / p

    def _save(self, q: A.Query, f: A.SaveStrategy) -> QueryResult:
        from .strategies import save_strategy

        strategy = self._strategy(f.strategy)
        path = self._path(f.path)
        save_strategy(strategy, self.game, path)
        return self._result(q, SATISFIED, strategy=f.strategy, notes=(f"saved strategy {f.strategy} to {path}",))

    def _load(self, q: A.Query, f: A.LoadStrategy) -> QueryResult:
        from .strategies import load_strategy

        if not q.name:
            raise UnsupportedQuery("loadStrategy needs a name: strategy NAME = loadStrategy(\"file\")")
        graph = self.graph
        if not graph.complete:
            return self._result(q, INCONCLUSIVE, notes=(f"exploration stopped by {graph.stats.stopped_by}",))
        path = self._path(f.path)
        loaded = load_strategy(path, self.game, graph, name=q.name)
        self.strategies[q.name] = loaded
        notes = (f"loaded strategy {q.name} from {path}",)
        if loaded.objective == "loaded QTree":
            notes += ("a QTree file holds Q-values only: it is played without the shield it may have been "
                      "learned under",)
        return self._result(q, SATISFIED, strategy=q.name, notes=notes)

    def _simulate(self, q: A.Query, f: A.Simulate) -> QueryResult:
        from .simulation import run_simulate

        under = self._strategy(q.under) if q.under else None
        return run_simulate(self, q, f, under)


class _Unfinished(Exception):
    """A query under a strategy whose defining query was inconclusive."""


def unparse_formula(p: A.PathFormula) -> str:
    if p.operator == "U":
        return f"{p.quantifier}[ {unparse(p.body)} U {unparse(p.until)} ]"
    return f"{p.quantifier}{p.operator} {unparse(p.body)}"


def _cost(e: A.Expr, minimize: bool) -> str:
    atom = unparse(e)
    if atom in ("D", "cost", "distance"):
        return "distance"
    if atom in ("time", "t"):
        return "time"
    if atom == "reward" and not minimize:
        return "distance"  # reward = - D: maximising it minimises D
    raise UnsupportedQuery(f"unsupported objective {atom!r} (use D, time, or maxE(reward))")


def _with_target(graph: GameGraph, target: list[np.ndarray]) -> GameGraph:
    """The graph with its goal flags replaced by ``target`` holding in the stored successor (for the DP)."""
    goal = []
    for t, succ in enumerate(graph.succ):
        stored = succ >= 0
        g = np.zeros(succ.shape, dtype=bool)
        g[stored] = np.asarray(target[t + 1], dtype=bool)[succ[stored]]
        goal.append(g)
    return dataclasses.replace(graph, goal=goal, goal_safe=goal, root_goal=bool(target[0][0]))


def _all_actions(graph: GameGraph) -> list[np.ndarray]:
    """Every action the guards allow, per layer (plain ``A[] p`` quantifies over all of them)."""
    return [s[:, :, 0] != DISALLOWED for s in graph.succ]


def _permissive(s: Optional[Strategy]) -> Optional[PermissiveStrategy]:
    if s is None or isinstance(s, PermissiveStrategy):
        return s
    return PermissiveStrategy(s.name, "optimal", s.layers, [_best_mask(b, len(s.action_names)) for b in s.best],
                              s.action_names)


def _best_mask(best: np.ndarray, n_actions: int) -> np.ndarray:
    mask = np.zeros((len(best), n_actions), dtype=bool)
    ok = best >= 0
    mask[np.flatnonzero(ok), best[ok]] = True
    return mask


def _allowed(s: Strategy, graph: GameGraph) -> list[np.ndarray]:
    return _permissive(s).allowed


def results_to_json_lines(results: list[QueryResult]) -> str:
    """One JSON object per line per result (the CLI's ``--json``)."""
    return "\n".join(json.dumps(r.to_dict()) for r in results)


__all__ += ["results_to_json_lines", "unparse_formula"]
