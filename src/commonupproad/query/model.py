"""Run UPPAAL query text against the embedded engine: ``Model(game).query(text) -> QueryResult``.

Supported now (the paper's queries):

* ``E[] safe``, ``E<> goal``, ``control: A[] safe``, ``control: A<> goal``,
  ``control: A[ safe U goal ]`` — winning sets and permissive strategies;
* ``A[] safe under S``, ``A<> goal under S`` — verification under a strategy;
* ``minE/maxE(cost)[<=T] {..}->{..}: <> goal [under S]`` — exact DP (the
  observation braces are accepted; the DP uses the full state).

``safe`` is ``!collide() && !offroad()`` (either order, also the paper's
``!dStateEgo.detection.collide && !dStateEgo.detection.outside``); ``goal`` is
``goal()`` (or ``dStateEgo.detection.reach``).  Costs: ``D`` (the paper's
distance to goal), ``time`` / ``t``, ``reward`` (the negated distance, for
``maxE``).  Anything else raises UnsupportedQuery, one line, naming the part.
The bound ``[<=T]`` is the game's horizon (the game is built with it).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Optional, Union

import numpy as np

from ..engine.dp import OptimalStrategy, optimize
from ..engine.explore import GameGraph, Limits, explore
from ..engine.fixpoint import INCONCLUSIVE, PermissiveStrategy, solve
from ..engine.verify import verify_under
from ..errors import InputError
from . import ast as A
from .parser import parse_query, parse_query_file

Strategy = Union[PermissiveStrategy, OptimalStrategy]


class UnsupportedQuery(InputError):
    """A query that parses but that the engine cannot answer (yet)."""


@dataclass(frozen=True)
class QueryResult:
    query: str
    verdict: str  # "satisfied", "not satisfied", "inconclusive", or "done"
    seconds: float
    states: int
    strategy: Optional[str] = None  # the name under which a strategy was stored
    value: Optional[float] = None  # optimal expected cost / reward
    notes: tuple[str, ...] = ()


_COLLIDE = {"collide()", "dStateEgo.detection.collide"}
_OFFROAD = {"offroad()", "dStateEgo.detection.outside"}
_GOAL = {"goal()", "dStateEgo.detection.reach"}


def _atom(e: A.Expr) -> Optional[str]:
    if isinstance(e, A.Call) and not e.args:
        return f"{e.function}()"
    if isinstance(e, A.Name):
        return e.text
    return None


def classify(e: A.Expr) -> str:
    """'safe' or 'goal' for the predicate shapes the engine answers; UnsupportedQuery otherwise."""
    atom = _atom(e)
    if atom in _GOAL:
        return "goal"
    if isinstance(e, A.Binary) and e.op == "&&":
        parts = {_negated(e.left), _negated(e.right)}
        if None not in parts and any(p in _COLLIDE for p in parts) and any(p in _OFFROAD for p in parts):
            return "safe"
    if isinstance(e, A.Unary) and e.op == "!" and isinstance(e.operand, A.Binary) and e.operand.op == "||":
        parts = {_atom(e.operand.left), _atom(e.operand.right)}
        if parts & _COLLIDE and parts & _OFFROAD:
            return "safe"
    raise UnsupportedQuery("only !collide() && !offroad() and goal() are supported as state properties for now")


def _negated(e: A.Expr) -> Optional[str]:
    if isinstance(e, A.Unary) and e.op == "!":
        return _atom(e.operand)
    return None


@dataclass(eq=False)
class Model:
    """A game and the strategies that queries have stored on it (by name, as in verifyta)."""

    game: object
    limits: Limits = field(default_factory=Limits)
    strategies: dict[str, Strategy] = field(default_factory=dict)
    _graph: Optional[GameGraph] = None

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
        f = q.formula
        graph = self.graph
        under = self._strategy(q.under) if q.under else None
        if isinstance(f, (A.PathFormula, A.Control)) and not graph.complete:
            return QueryResult(q.text, INCONCLUSIVE, time.perf_counter() - start, graph.stats.states,
                               notes=(f"exploration stopped by {graph.stats.stopped_by}",))
        if isinstance(f, A.Control):
            objective = self._objective(f.formula, control=True)
            res = solve(graph, objective, under=_permissive(under), name=q.name or "")
            if q.name and res.strategy is not None:
                self.strategies[q.name] = res.strategy
            return QueryResult(q.text, res.verdict, time.perf_counter() - start, graph.stats.states, q.name)
        if isinstance(f, A.PathFormula):
            objective = self._objective(f, control=False)
            if under is not None:
                if f.quantifier != "A":
                    raise UnsupportedQuery("E[] / E<> under a strategy is not supported yet")
                res = verify_under(graph, _allowed(under, graph), objective)
            else:
                res = solve(graph, objective)
            return QueryResult(q.text, res.verdict, time.perf_counter() - start, graph.stats.states)
        if isinstance(f, A.Optimize):
            return self._optimize(q, f, under, start)
        raise UnsupportedQuery(f"{q.kind} queries are not supported by the engine yet")

    # ---------------------------------------------------------------- helpers
    def _strategy(self, name: str) -> Strategy:
        if name not in self.strategies:
            known = ", ".join(self.strategies) or "none"
            raise UnsupportedQuery(f"unknown strategy {name!r} (stored so far: {known})")
        return self.strategies[name]

    @staticmethod
    def _objective(p: A.PathFormula, control: bool) -> str:
        if p.operator == "U":
            if classify(p.body) != "safe" or classify(p.until) != "goal":
                raise UnsupportedQuery("only A[ safe U goal ] is supported")
            if not control or p.quantifier != "A":
                raise UnsupportedQuery("until is supported as control: A[ safe U goal ] only")
            return "A[ safe U goal ]"
        kind = classify(p.body)
        op = "[]" if p.operator == "[]" else "<>"
        wanted = {"[]": "safe", "<>": "goal"}[op]
        if kind != wanted:
            raise UnsupportedQuery(f"{p.quantifier}{op} is supported with the {wanted} property")
        if control and p.quantifier != "A":
            raise UnsupportedQuery("control: takes an A[] / A<> / A[ U ] formula")
        return f"{p.quantifier}{op} {kind}"

    def _optimize(self, q: A.Query, f: A.Optimize, under, start) -> QueryResult:
        graph = self.graph
        if not graph.complete:
            return QueryResult(q.text, INCONCLUSIVE, time.perf_counter() - start, graph.stats.states)
        if classify(f.goal) != "goal" and not _is_time_goal(f.goal):
            raise UnsupportedQuery("minE/maxE needs <> goal() or <> time >= T")
        cost = _cost(f.objective, f.minimize)
        strategy = optimize(graph, cost, minimize=f.minimize or cost == "distance", under=_permissive(under),
                            name=q.name or "optimal")
        value = strategy.value if f.minimize or cost != "distance" else -strategy.value
        if q.name:
            self.strategies[q.name] = strategy
        return QueryResult(q.text, "done", time.perf_counter() - start, graph.stats.states, q.name, value)


def _is_time_goal(e: A.Expr) -> bool:
    return isinstance(e, A.Binary) and e.op in (">=", ">") and _atom(e.left) in ("time", "t")


def _cost(e: A.Expr, minimize: bool) -> str:
    atom = _atom(e)
    if atom in ("D", "cost", "distance"):
        return "distance"
    if atom in ("time", "t"):
        return "time"
    if atom == "reward" and not minimize:
        return "distance"  # reward = - D: maximising it minimises D
    raise UnsupportedQuery(f"unsupported objective {atom or 'expression'!r} (use D, time, or maxE(reward))")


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
