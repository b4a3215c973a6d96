"""UPPAAL queries on a network: state properties compiled over the flat state tuple, path formulas and
timed games answered by fixpoints on the explored graph, strategies by name, minE/maxE by exact DP."""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from collections.abc import Mapping
from typing import Optional

from ...errors import InputError
from ..lang.ast import Expr, dotted
from ..lang.checker import CheckedModel, check_property, query_scope
from ..lang.types import describe
from ...query.expressions import unparse
from ...query.model import QueryResult
from ..evaluate.values import VT
from . import graph as G
from .network import Network, UnsupportedModel


class UnsupportedQuery(InputError):
    """A query the verifier does not answer (one line)."""


@dataclass
class Strategy:
    name: str
    moves: Mapping  # state index -> set of allowed successor positions
    kind: str  # safety / reach


@dataclass
class Compiled:
    fn: object  # (state tuple) -> bool / number
    clocks: list = field(default_factory=list)  # constants compared with clocks


# =================================================================== state properties
class PropertyCompiler:
    """Query expressions -> Python functions of the state tuple ``_S``.

    Each expression is typed first by the language checker in the model's scope (``checked``: the
    model's :class:`~..lang.checker.CheckedModel`); the code reads those types (int or double arithmetic,
    clocks) and takes from the network only where each variable is stored."""

    def __init__(self, net: Network, where: str, source: Optional[str] = None,
                 checked: Optional[CheckedModel] = None):
        self.net = net
        self.where = where
        self.source = source  # where the query text is (file, ``-q N``), for line:column in messages
        self.checked = checked if checked is not None else checked_model(net)
        self.at: list = []  # (line, column) of the query and of the expressions being compiled
        self.constants: list[int] = []
        self.ns = {"_qdiv": _qdiv, "_qmod": _qmod, "_load": net.load}
        self.n = 0
        self.depth = 0  # of the expression being compiled (0: a query's whole expression)

    def fail(self, message: str):
        pos = next((p for p in reversed(self.at) if p and p[0]), None)
        if pos is not None and self.source is not None:
            raise UnsupportedQuery(f"{self.source}:{pos[0]}:{pos[1]}: {message}")
        raise UnsupportedQuery(f"{self.where}: {message}")

    def compile(self, e: Expr):
        code, _ = self.expr(e)
        src = f"def _q(_S):\n    return {code}\n"
        exec(compile(src, "<uppaal query>", "exec"), self.ns)
        return self.ns["_q"]

    # value access ---------------------------------------------------------------------
    def _resolve(self, parts: tuple):
        """(code, VT or 'bool-loc') for a dotted name."""
        net = self.net
        head = parts[0]
        proc = next((k for k, p in enumerate(net.processes) if p.name == head), None)
        if proc is not None and len(parts) >= 2:
            p = net.processes[proc]
            li = p.location_index(parts[1])
            if li >= 0 and len(parts) == 2:
                return f"(_S[{proc}] == {li})", VT("bool", 0, 1)
            sym = p.scope.names.get(parts[1])
            if sym is None:
                self.fail(f"process {head} has no location or variable '{parts[1]}'")
            return self._from_symbol(sym, parts[1:], f"{head}.{parts[1]}")
        if head == "deadlock" and len(parts) == 1:
            return "_dead(_S)", VT("bool", 0, 1)
        sym = net.global_scope.lookup(head)
        if sym is None:
            self.fail(f"unknown name '{head}'")
        return self._from_symbol(sym, parts, head)

    def _from_symbol(self, sym, parts: tuple, shown: str):
        if sym.kind == "const":
            return self._const_path(sym.value, sym.t, parts[1:], shown)
        if sym.kind != "gvar":
            self.fail(f"'{shown}' is not a variable")
        if sym.t.const:
            return self._const_path(self.net.ns[sym.py], sym.t, parts[1:], shown)
        t = sym.t
        idx = self.net.var_index[sym.py]
        off = 0
        for part in parts[1:]:
            if t.kind != "struct" or t.field_index(part) < 0:
                self.fail(f"'{shown}' has no field '{part}'")
            k = t.field_index(part)
            off += sum(_leaves(ft) for _, ft in t.fields[:k])
            t = t.fields[k][1]
            shown += "." + part
        return ("@", idx + off, t, shown)

    def _const_path(self, value, t: VT, parts: tuple, shown: str):
        for part in parts:
            if t.kind != "struct" or t.field_index(part) < 0:
                self.fail(f"'{shown}' has no field '{part}'")
            k = t.field_index(part)
            value, t = value[k], t.fields[k][1]
        return ("=", value, t, shown)

    def _scalar(self, e: Expr, r) -> tuple:
        """(code, the checker's type) of the variable, constant or location ``e`` resolved to ``r``."""
        t = e.type
        if isinstance(r[0], str) and r[0] in ("@", "="):
            kind, a, _, shown = r
            if t.kind not in ("int", "bool", "double", "clock"):
                self.fail(f"'{shown}' is a {describe(t)} value, not a number")
            if t.kind == "clock" and t.hybrid:
                self.fail(f"'{shown}' is a hybrid clock: symbolic queries abstract hybrid clocks away")
            if kind == "=":
                return (repr(float(a)) if t.kind in ("double", "clock") else repr(int(a))), t
            return f"_S[{a}]", t
        return r[0], t

    def _path(self, e):
        """An lvalue-like expression: ('@', first leaf, VT, shown) / ('=', value, VT, shown) / (code, VT)."""
        text = dotted(e)
        if text is not None:
            return self._resolve(tuple(text.split(".")))
        if e.kind == "member":
            base = self._path(e.args[0])
            if base is None or base[0] not in ("@", "="):
                self.fail("field access on a computed value")
            kind, a, t, shown = base
            if t.kind != "struct" or t.field_index(e.value) < 0:
                self.fail(f"'{shown}' has no field '{e.value}'")
            k = t.field_index(e.value)
            if kind == "=":
                return ("=", a[k], t.fields[k][1], f"{shown}.{e.value}")
            return ("@", a + sum(_leaves(ft) for _, ft in t.fields[:k]), t.fields[k][1], f"{shown}.{e.value}")
        if e.kind == "index":
            base = self._path(e.args[0])
            if base is None or base[0] not in ("@", "="):
                self.fail("indexing a computed value")
            kind, a, t, shown = base
            if t.kind != "array":
                self.fail(f"'{shown}' is not an array")
            i = self._const_index(e.args[1])
            if not 0 <= i < t.size:
                self.fail(f"index {i} out of range [0,{t.size - 1}] of '{shown}'")
            if kind == "=":
                return ("=", a[i], t.elem, f"{shown}[{i}]")
            return ("@", a + i * _leaves(t.elem), t.elem, f"{shown}[{i}]")
        return None

    def _const_index(self, e) -> int:
        if e.kind == "int":
            return e.value
        code, t = self.expr(e)
        if "_S" in code:
            self.fail("array indices in queries must be constant")
        v = eval(code, dict(self.ns))
        return int(v)

    # expressions ----------------------------------------------------------------------
    def expr(self, e) -> tuple:
        if not self.depth:  # a query's expression: typed once, in this model's scope
            diags = check_property(self.checked, e)
            if diags:
                d = diags[0]
                self.at.append((d.line, d.column))
                self.fail(d.message)
        self.at.append(e.pos)
        self.depth += 1
        try:
            return self._expr(e)
        finally:
            self.depth -= 1
            self.at.pop()

    def _expr(self, e) -> tuple:
        """(Python code, the checker's type of ``e``)."""
        k = e.kind
        if k in ("int", "double"):
            return repr(e.value), e.type
        if k == "bool":
            return ("True" if e.value else "False"), e.type
        if k in ("id", "member", "index"):
            return self._scalar(e, self._path(e))
        if k == "unary":
            code, _ = self.expr(e.args[0])
            if e.op in ("!", "not"):
                return f"(not {code})", e.type
            return f"({e.op}{code})", e.type
        if k == "binary":
            return self.binary(e), e.type
        if k == "ternary":
            c, _ = self.expr(e.args[0])
            a, _ = self.expr(e.args[1])
            b, _ = self.expr(e.args[2])
            return f"({a} if {c} else {b})", e.type
        if k == "call":
            return self.call(e), e.type
        self.fail(f"unsupported expression '{k}'")

    def binary(self, e: Expr) -> str:
        """The code of a binary operation: integer ``/`` and ``%`` of the checker's int operands truncate as
        in C, a double operand makes them the doubles' (``_qdiv``, ``_qmod``)."""
        op = e.op
        left, right = e.args
        a, _ = self.expr(left)
        b, _ = self.expr(right)
        if op in ("&&", "and"):
            return f"({a} and {b})"
        if op in ("||", "or"):
            return f"({a} or {b})"
        if op == "imply":
            return f"((not {a}) or {b})"
        if op in ("<", "<=", ">", ">=", "==", "!="):
            for clock, other in ((left, right), (right, left)):
                if clock.type.kind == "clock":
                    self.clock_constraint(op, other)
            return f"({a} {op} {b})"
        if left.type.kind == "clock" or right.type.kind == "clock":
            self.fail("clocks in queries may only be compared with constants (x ~ c)")
        if op in ("/", "%"):
            what = f"{self.where}: {'division' if op == '/' else 'modulo'} by zero in {unparse(e)!r}"
            return f"{'_qdiv' if op == '/' else '_qmod'}({a}, {b}, {what!r})"
        if op in ("+", "-", "*"):
            return f"({a} {op} {b})"
        self.fail(f"operator '{op}' is not supported in queries")

    def clock_constraint(self, op: str, other_e: Expr) -> None:
        if op in ("<", ">", "!="):
            self.fail(f"strict clock constraint '{op}' in a query: integer-time verification is exact only "
                      "for closed constraints (<=, >=, ==)")
        if other_e.type.kind == "clock":
            self.fail("clock differences in queries are not digitised")
        code, _ = self.expr(other_e)
        if "_S" in code:
            self.fail("a clock bound in a query must be a constant")
        v = eval(code, dict(self.ns))
        if v != int(v):
            self.fail(f"clock bound {v} is not an integer: digitisation cannot treat it exactly")
        self.constants.append(int(v))

    def call(self, e: Expr) -> str:
        function = e.value
        sym = self.net.global_scope.lookup(function)
        if sym is None or sym.kind != "func":
            self.fail(f"unknown function '{function}'")
        args = []
        for a, (pname, pt, ref) in zip(e.args, sym.params):
            if ref or not pt.scalar:
                self.fail(f"'{function}': only scalar value parameters can be passed in queries")
            args.append(self.expr(a)[0])
        self.n += 1
        fname = f"_f{self.n}"
        self.ns[fname] = self.net.ns[sym.py]
        return f"(_load(_S), {fname}({', '.join(args)}))[1]"


def checked_model(net: Network) -> CheckedModel:
    """The scopes of the network's model in which its queries are typed (its declarations, typed by the
    checker: those the network was built from)."""
    return net.checked if net.checked is not None else query_scope(net.model)


def _leaves(t: VT) -> int:
    if t.kind == "array":
        return t.size * _leaves(t.elem)
    if t.kind == "struct":
        return sum(_leaves(ft) for _, ft in t.fields)
    if t.kind == "clock" and t.hybrid:
        return 0
    return 1


def _qdiv(a, b, what: str = "division by zero in a query"):
    """C division of a query (truncating integers); a zero divisor -- integer or double -- is an error
    naming the expression: a query's value must not silently become inf or NaN."""
    if b == 0:
        raise InputError(what)
    if isinstance(a, float) or isinstance(b, float):
        return a / b
    q = abs(a) // abs(b)
    return q if (a < 0) == (b < 0) else -q


def _qmod(a, b, what: str = "modulo by zero in a query"):
    if b == 0:
        raise InputError(what)
    if isinstance(a, float) or isinstance(b, float):
        return math.fmod(a, b)
    r = abs(a) % abs(b)
    return -r if a < 0 else r
