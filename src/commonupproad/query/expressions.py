"""State properties and expressions of queries, compiled to vectorised numpy functions.

``compile_expression(expr, game)`` turns a query expression into a
:class:`CompiledExpr`; calling it on a layer's fixed-point states ``(N, D)``
at game time ``t`` (periods since the start) returns one value per state.

Names (evaluated on the *stored* state, i.e. at a period boundary):

============================  ================================================================
``collide()``, ``offroad()``  the engine's predicates on the state at scenario step ``t0 + t k``
``goal()``                    the goal region (commonroad-io ``is_reached``) at that time step
``x``, ``y``                  ego position (m)
``theta`` / ``orientation`` / ``heading`` / ``psi``   ego heading (rad)
``v`` / ``velocity`` / ``speed``                      ego speed (m/s)
``dist_goal()`` / ``distance``                        distance (m) to the goal region (0 inside)
``time``                      game time in seconds (``t * period``)
``t`` / ``step`` / ``counter``  game time in periods (as the exported models' ``t`` / ``counter``)
``time_step``                 the scenario time step ``t0 + t k``
``period``, ``dt``            the period and the scenario time step (s)
``MAXT`` / ``MAXTIME``          the horizon (periods; ``MAXTIME`` as in the paper's models)
a state label                 its raw fixed-point integer (``game.state_labels``, e.g. ``x_cm``)
``state[i]``                  the raw fixed-point integer of dimension ``i``
============================  ================================================================

A state label that coincides with an alias (``x`` of the unicycle, ...) means
the alias; use ``state[i]`` for its integer.  The paper's names
``dStateEgo.detection.collide`` / ``.outside`` / ``.reach`` are accepted too.
Functions: ``abs fabs sqrt min max pow floor ceil round``.  Operators: ``! - +
* / % + - < <= > >= == != && || imply ?:``; numbers are truthy when non-zero.
Integer ``/`` and ``%`` truncate as in C.  A divisor that is 0 in a state where
the quotient counts is an error (:class:`~.errors.EvaluationError`, one line
naming the expression, the game time and the state), for integers and floats
alike: a constant zero divisor is refused when the query is compiled, one that
is 0 only in some states when a layer is evaluated.  The right operand of
``&&``, ``||``, ``imply`` and the branches of ``?:`` count only where C would
evaluate them (``v != 0 && 10 / v > 1`` is fine where ``v`` is 0).
``D`` and ``reward`` are accumulated costs (the paper's hybrid clocks): they
are no state property and may only be the objective of ``minE``/``maxE`` or
be printed by ``simulate``.
"""
from __future__ import annotations

import math
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from ..uppaal.lang.ast import Expr, dotted
from .errors import EvaluationError, UnsupportedQuery

_COLLIDE = ("collide()", "dStateEgo.detection.collide")
_OFFROAD = ("offroad()", "dStateEgo.detection.outside")
_GOAL = ("goal()", "dStateEgo.detection.reach")
_ALIASES = {
    "x": "x", "y": "y",
    "theta": "theta", "orientation": "theta", "heading": "theta", "psi": "theta",
    "v": "v", "velocity": "v", "speed": "v",
}
_PREDICATES = {"collide": "collide", "offroad": "offroad", "goal": "goal"}
_PAPER_PREDICATES = {"dStateEgo.detection.collide": "collide", "dStateEgo.detection.outside": "offroad",
                     "dStateEgo.detection.reach": "goal"}
_ACCUMULATED = ("D", "reward", "cost")
_FUNCTIONS: dict[str, tuple[int, int, Callable]] = {  # name: (min args, max args, numpy function)
    "abs": (1, 1, np.abs), "fabs": (1, 1, np.abs), "sqrt": (1, 1, np.sqrt), "floor": (1, 1, np.floor),
    "ceil": (1, 1, np.ceil), "round": (1, 1, lambda a: np.floor(a + 0.5)),
    "min": (2, 2, np.minimum), "max": (2, 2, np.maximum), "pow": (2, 2, np.power),
}


class Env:
    """One evaluation: the states of a layer at game time ``t``, with the costly parts computed once."""

    def __init__(self, game, states: np.ndarray, t: int):
        self.game = game
        self.states = np.ascontiguousarray(np.atleast_2d(states), dtype=np.int64)
        self.t = int(t)
        self.n = len(self.states)
        self._pose = None
        self._preds = None
        self._dist = None
        self.live = None  # bool (N,): the states whose value counts (None: all)

    @contextmanager
    def only(self, mask):
        """Evaluate the right operand of ``&&`` / ``||`` or a branch of ``?:`` where it counts: ``mask``."""
        saved = self.live
        m = np.broadcast_to(np.asarray(mask, dtype=bool), (self.n,))
        self.live = m if saved is None else saved & m
        try:
            yield
        finally:
            self.live = saved

    def zero_divisor(self, zero, text: str, op: str) -> None:
        """EvaluationError when a divisor is 0 in a state whose value counts."""
        hits = np.broadcast_to(np.asarray(zero, dtype=bool), (self.n,))
        if self.live is not None:
            hits = hits & self.live
        if not hits.any():
            return
        i = int(np.flatnonzero(hits)[0])
        labels = tuple(getattr(self.game, "state_labels", ()))
        row = self.states[i]
        state = ", ".join(f"{labels[j] if j < len(labels) else f'state[{j}]'}={int(row[j])}" for j in range(len(row)))
        what = "division" if op == "/" else "modulo"
        raise EvaluationError(f"{what} by zero in {text!r} at game time t={self.t} in {int(hits.sum())} of "
                              f"{self.n} state(s), e.g. {state}")

    def pose(self, which: str) -> np.ndarray:
        if self._pose is None:
            if self.n:
                x, y, th, v = self.game.dynamics.pose(self.game.ego_real(self.states))
                self._pose = {"x": x, "y": y, "theta": th, "v": v}
            else:
                self._pose = {k: np.zeros(0) for k in ("x", "y", "theta", "v")}
        return np.asarray(self._pose[which], dtype=float)

    def predicate(self, which: str) -> np.ndarray:
        if self._preds is None:
            if self.n:
                off, col, goal = self.game.check_states(self.states, self.t)
                self._preds = {"offroad": off, "collide": col, "goal": goal}
            else:
                self._preds = {k: np.zeros(0, dtype=bool) for k in ("offroad", "collide", "goal")}
        return np.asarray(self._preds[which], dtype=bool)

    def distance(self) -> np.ndarray:
        if self._dist is None:
            self._dist = self.game.distance_to_goal(self.states) if self.n else np.zeros(0)
        return np.asarray(self._dist, dtype=float)


@dataclass(frozen=True)
class CompiledExpr:
    """A query expression as a vectorised function of (states (N, D), layer t)."""

    text: str
    boolean: bool  # the expression is a truth value (comparison, predicate, logic)
    constant: bool  # it does not depend on the state or time
    fn: Callable[[Env], np.ndarray]
    game: object

    def __call__(self, states: np.ndarray, t: int, live: Optional[np.ndarray] = None) -> np.ndarray:
        """Values per state; ``live`` (bool (N,)): the states whose value counts (a zero divisor elsewhere
        is no error)."""
        env = Env(self.game, states, t)
        if live is not None:
            env.live = np.broadcast_to(np.asarray(live, dtype=bool), (env.n,))
        return np.broadcast_to(np.asarray(self.fn(env)), (env.n,)).copy()

    def holds(self, states: np.ndarray, t: int) -> np.ndarray:
        """Truth value per state (numbers are true when non-zero)."""
        return _truth(self(states, t))

    def layer_masks(self, layers: list[np.ndarray], deadline=None) -> list[np.ndarray]:
        """``holds`` on every layer of a game graph: one bool array (N_t,) per layer t (``deadline``: a
        :class:`~..engine.deadline.Deadline` consulted before each layer)."""
        out = []
        for t, layer in enumerate(layers):
            if deadline is not None:
                deadline.check(f"evaluating {self.text!r}", t)
            out.append(self.holds(layer, t))
        return out

    def value(self) -> float:
        """The value of a constant expression (UnsupportedQuery if it depends on the state)."""
        if not self.constant:
            raise UnsupportedQuery(f"{self.text!r} must be a constant here (it depends on the state)")
        v = np.asarray(self.fn(Env(self.game, np.zeros((1, self.game.dim), dtype=np.int64), 0)))
        return float(v.reshape(-1)[0])


def builtin_property(e: Expr) -> Optional[str]:
    """'safe' for ``!collide() && !offroad()`` (any order, also ``!(collide() || offroad())``), 'goal' for
    ``goal()`` (and the paper's names); None for any other expression.

    These two keep the engine's exact semantics: checked at every scenario time step inside a period.
    """
    atom = _atom(e)
    if atom in _GOAL:
        return "goal"
    if e.kind == "binary" and e.op == "&&":
        parts = {_negated(e.args[0]), _negated(e.args[1])}
        if None not in parts and parts & set(_COLLIDE) and parts & set(_OFFROAD):
            return "safe"
    if e.kind == "unary" and e.op == "!" and e.args[0].kind == "binary" and e.args[0].op == "||":
        parts = {_atom(e.args[0].args[0]), _atom(e.args[0].args[1])}
        if parts & set(_COLLIDE) and parts & set(_OFFROAD):
            return "safe"
    return None


def compile_expression(e: Expr, game, text: str = "", extra: Optional[dict] = None) -> CompiledExpr:
    """Compile ``e`` for ``game``; UnsupportedQuery (one line) names anything unknown.

    ``extra`` maps further names to functions of the Env (used by ``simulate`` for ``D``/``reward``).
    """
    fn, boolean, constant = _Compiler(game, extra or {}).compile(e)
    return CompiledExpr(text or unparse(e), boolean, constant, fn, game)


class _Compiler:
    def __init__(self, game, extra: dict):
        self.game = game
        self.extra = extra
        self.labels = tuple(game.state_labels)

    def compile(self, e: Expr) -> tuple[Callable, bool, bool]:
        """(function of Env, is boolean, is constant); an UnsupportedQuery names the line:column of the
        innermost construct it concerns (where the parser recorded one)."""
        try:
            return self._compile(e)
        except UnsupportedQuery as err:
            pos = e.pos
            if getattr(err, "located", False) or not pos[0]:
                raise
            located = UnsupportedQuery(f"query {pos[0]}:{pos[1]}: {err}")
            located.located = True
            raise located from None

    def _compile(self, e: Expr) -> tuple[Callable, bool, bool]:
        k = e.kind
        if k in ("int", "double"):
            v = e.value
            return (lambda env: np.asarray(v)), False, True
        if k == "bool":
            b = e.value
            return (lambda env: np.asarray(b)), True, True
        if k in ("id", "member"):
            text = dotted(e)
            if text is None:
                raise UnsupportedQuery(f"unknown name {unparse(e)!r} in a query expression")
            return self.name(text)
        if k == "call":
            return self.call(e)
        if k == "index":
            return self.index(e)
        if k == "unary":
            f, b, c = self.compile(e.args[0])
            if e.op == "!":
                return (lambda env: ~_truth(f(env))), True, c
            if e.op == "-":
                return (lambda env: -_num(f(env))), False, c
            return (lambda env: _num(f(env))), False, c
        if k == "binary":
            return self.binary(e)
        if k == "ternary":
            fc, _, cc = self.compile(e.args[0])
            ft, bt, ct = self.compile(e.args[1])
            fo, bo, co = self.compile(e.args[2])

            def conditional(env):
                c = _truth(fc(env))
                if env is None:
                    return ft(env) if bool(np.asarray(c).reshape(-1)[0]) else fo(env)
                with env.only(c):
                    then = ft(env)
                with env.only(~c):
                    other = fo(env)
                return np.where(c, then, other)

            return conditional, bt and bo, cc and ct and co
        raise UnsupportedQuery(f"unsupported expression {unparse(e)!r}")

    def name(self, name: str) -> tuple[Callable, bool, bool]:
        game = self.game
        if name in self.extra:
            return self.extra[name], False, False
        if name in _PAPER_PREDICATES:
            which = _PAPER_PREDICATES[name]
            return (lambda env: env.predicate(which)), True, False
        if name in _ALIASES:
            which = _ALIASES[name]
            return (lambda env: env.pose(which)), False, False
        if name == "time":
            period = game.period
            return (lambda env: np.asarray(env.t * period)), False, False
        if name in ("t", "step", "counter"):
            return (lambda env: np.asarray(env.t)), False, False
        if name == "time_step":
            return (lambda env: np.asarray(game.time_step(env.t))), False, False
        if name == "distance":
            return (lambda env: env.distance()), False, False
        if name in ("MAXT", "MAXTIME"):  # MAXTIME: the paper's models' name
            h = game.horizon
            return (lambda env: np.asarray(h)), False, True
        if name == "period":
            p = game.period
            return (lambda env: np.asarray(p)), False, True
        if name == "dt":
            dt = game.task.dt
            return (lambda env: np.asarray(dt)), False, True
        if name in self.labels:
            j = self.labels.index(name)
            return (lambda env: env.states[:, j]), False, False
        if name in _ACCUMULATED:
            raise UnsupportedQuery(f"{name} is an accumulated cost, not a state property: use it as the "
                                   "objective of minE/maxE (or print it with simulate)")
        known = ", ".join(sorted(set(_ALIASES) | set(self.labels) | {"time", "step", "time_step", "MAXT"}))
        raise UnsupportedQuery(f"unknown name {name!r} in a query expression (known: {known}, collide(), "
                               "offroad(), goal(), dist_goal())")

    def call(self, e: Expr) -> tuple[Callable, bool, bool]:
        function = e.value
        if function in _PREDICATES:
            if e.args:
                raise UnsupportedQuery(f"{function}() takes no arguments")
            which = _PREDICATES[function]
            return (lambda env: env.predicate(which)), True, False
        if function == "dist_goal":
            if e.args:
                raise UnsupportedQuery("dist_goal() takes no arguments")
            return (lambda env: env.distance()), False, False
        if function in _FUNCTIONS:
            lo, hi, np_fn = _FUNCTIONS[function]
            if not lo <= len(e.args) <= hi:
                raise UnsupportedQuery(f"{function}() takes {lo} argument{'s' if lo > 1 else ''}")
            parts = [self.compile(a) for a in e.args]
            fns = [p[0] for p in parts]
            constant = all(p[2] for p in parts)
            return (lambda env: np_fn(*(_num(f(env)) for f in fns))), False, constant
        raise UnsupportedQuery(f"unknown function {function}() in a query expression")

    def index(self, e: Expr) -> tuple[Callable, bool, bool]:
        target, i_expr = e.args
        if not (target.kind == "id" and target.value == "state"):
            raise UnsupportedQuery(f"unsupported indexing {unparse(e)!r} (only state[i])")
        fi, _, ci = self.compile(i_expr)
        if not ci:
            raise UnsupportedQuery("the index of state[i] must be a constant")
        i = fi(None)
        j = int(np.asarray(i).reshape(-1)[0])
        if not 0 <= j < len(self.labels):
            raise UnsupportedQuery(f"state[{j}] is out of range (the state has {len(self.labels)} dimensions)")
        return (lambda env: env.states[:, j]), False, False

    def binary(self, e: Expr) -> tuple[Callable, bool, bool]:
        fl, _, cl = self.compile(e.args[0])
        fr, _, cr = self.compile(e.args[1])
        c = cl and cr
        op = e.op
        if op in ("&&", "||", "imply"):
            return _short_circuit(op, fl, fr), True, c
        if op in _COMPARE:
            cmp = _COMPARE[op]
            return (lambda env: cmp(_num(fl(env)), _num(fr(env)))), True, c
        if op in _ARITH:
            ar = _ARITH[op]
            if op in ("/", "%"):
                text = unparse(e)
                if cr and np.any(np.asarray(fr(None)) == 0):
                    raise UnsupportedQuery(f"{'division' if op == '/' else 'modulo'} by zero in {text!r}")

                def divide(env):
                    a, b = _num(fl(env)), _num(fr(env))
                    zero = np.asarray(b) == 0
                    if env is not None:
                        env.zero_divisor(zero, text, op)
                    elif zero.any():
                        raise EvaluationError(f"{'division' if op == '/' else 'modulo'} by zero in {text!r}")
                    return ar(a, b)

                return divide, False, c
            return (lambda env: ar(_num(fl(env)), _num(fr(env)))), False, c
        raise UnsupportedQuery(f"unsupported operator {op!r}")


def _short_circuit(op: str, fl: Callable, fr: Callable) -> Callable:
    """``&&`` / ``||`` / ``imply``: the right operand counts only where the left one does not decide."""

    def fn(env):
        a = _truth(fl(env))
        if env is None:
            decided = bool(np.asarray(a).reshape(-1)[0]) == (op == "||")
            b = np.asarray(False) if decided else _truth(fr(env))
        else:
            with env.only(a if op in ("&&", "imply") else ~a):
                b = _truth(fr(env))
        if op == "&&":
            return a & b
        if op == "||":
            return a | b
        return ~a | b

    return fn


_COMPARE = {"<": np.less, "<=": np.less_equal, ">": np.greater, ">=": np.greater_equal,
            "==": np.equal, "!=": np.not_equal}


def _divide(a, b):
    with np.errstate(divide="ignore", invalid="ignore"):
        if np.issubdtype(np.result_type(a, b), np.integer):  # C-like integer division (toward zero)
            q = np.trunc(np.true_divide(a, np.where(b == 0, 1, b)))
            return np.where(b == 0, 0, q).astype(np.int64)
        return np.true_divide(a, b)


def _mod(a, b):
    if np.issubdtype(np.result_type(a, b), np.integer):
        safe = np.where(b == 0, 1, b)
        return np.where(b == 0, 0, np.fmod(a, safe))
    with np.errstate(invalid="ignore"):  # (a zero divisor where the value does not count)
        return np.fmod(a, b)


_ARITH = {"+": np.add, "-": np.subtract, "*": np.multiply, "/": _divide, "%": _mod}


def _truth(v) -> np.ndarray:
    v = np.asarray(v)
    return v if v.dtype == np.bool_ else v != 0


def _num(v) -> np.ndarray:
    v = np.asarray(v)
    return v.astype(np.int64) if v.dtype == np.bool_ else v


def _atom(e: Expr) -> Optional[str]:
    if e.kind == "call" and not e.args:
        return f"{e.value}()"
    return dotted(e)


def _negated(e: Expr) -> Optional[str]:
    if e.kind == "unary" and e.op == "!":
        return _atom(e.args[0])
    return None


_PREC = {"imply": 1, "||": 2, "&&": 3, "==": 4, "!=": 4, "<": 5, "<=": 5, ">": 5, ">=": 5, "+": 6, "-": 6,
         "*": 7, "/": 7, "%": 7}


def unparse(e: Expr, parent: int = 0) -> str:
    """Query text of an expression (fully reparsable)."""
    k = e.kind
    if k in ("int", "double"):
        return repr(e.value) if isinstance(e.value, float) and not math.isinf(e.value) else str(e.value)
    if k == "bool":
        return "true" if e.value else "false"
    if k == "id":
        return e.value
    if k == "call":
        return f"{e.value}({', '.join(unparse(a) for a in e.args)})"
    if k == "index":
        return f"{unparse(e.args[0], 9)}[{unparse(e.args[1])}]"
    if k == "member":
        return f"{unparse(e.args[0], 9)}.{e.value}"
    if k == "unary":
        operand = unparse(e.args[0], 8)
        if e.op in "+-" and operand[:1] in "+-":  # "-(-x)": "--x" is a decrement
            operand = f"({operand})"
        return f"{e.op}{operand}"
    if k == "binary" and e.op in _PREC:
        p = _PREC[e.op]
        op = f" {e.op} "
        text = unparse(e.args[0], p) + op + unparse(e.args[1], p + 1)
        return f"({text})" if p < parent else text
    if k == "ternary":
        text = f"{unparse(e.args[0], 1)} ? {unparse(e.args[1])} : {unparse(e.args[2])}"
        return f"({text})" if parent else text
    return repr(e)
