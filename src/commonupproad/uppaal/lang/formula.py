"""The parts of UPPAAL queries around their state properties (immutable dataclasses), as the language
front end's query grammar (``uppaal.lang.query``) builds them: path formulas, ``control:``, ``minE``/``maxE``,
``simulate``, strategies and ``under``.

A state property is an expression of the one syntax tree of declarations and expressions
(:class:`~commonupproad.uppaal.lang.ast.Expr`); checked in a model's scope
(:func:`~commonupproad.uppaal.lang.checker.check_property`) every node of it carries its type.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional, Union

from .ast import Expr


# ------------------------------------------------------------------------------ queries
@dataclass(frozen=True)
class PathFormula:
    """``A[] p``, ``A<> p``, ``E[] p``, ``E<> p``, or ``A[ p U q ]`` / ``E[ p U q ]``."""

    quantifier: str  # "A" or "E"
    operator: str  # "[]", "<>", "U"
    body: Expr
    until: Optional[Expr] = None  # the right operand of U


@dataclass(frozen=True)
class Control:
    """``control: A[] p`` and friends: synthesis of a (permissive) winning strategy."""

    formula: PathFormula


@dataclass(frozen=True)
class Optimize:
    """``minE(expr)[<=T] {discrete}->{continuous}: <> goal``."""

    minimize: bool
    objective: Expr
    bound: Expr
    goal: Expr
    discrete: tuple[Expr, ...] = ()
    continuous: tuple[Expr, ...] = ()
    observation: bool = False  # whether a {..}->{..} observation was given
    steps: bool = False  # the bound counts steps ([#<=T]) instead of time


@dataclass(frozen=True)
class Estimate:
    """``E[<=T; N] (max: expr)``: statistical estimate of the expected max/min of expr over N runs."""

    aggregate: str  # "max" or "min"
    expr: Expr
    bound: Expr
    runs: int
    steps: bool = False


@dataclass(frozen=True)
class Simulate:
    bound: Expr
    runs: int
    expressions: tuple[Expr, ...]


@dataclass(frozen=True)
class SaveStrategy:
    path: str
    strategy: str


@dataclass(frozen=True)
class LoadStrategy:
    path: str
    discrete: tuple[Expr, ...] = ()
    continuous: tuple[Expr, ...] = ()


Formula = Union[PathFormula, Control, Optimize, Simulate, SaveStrategy, LoadStrategy, "Estimate"]


@dataclass(frozen=True)
class Query:
    """One query: an optional ``strategy NAME =``, a formula and an optional ``under NAME``."""

    formula: Formula
    name: Optional[str] = None
    under: Optional[str] = None
    text: str = ""
    line: int = 1

    @property
    def kind(self) -> str:
        f = self.formula
        if isinstance(f, PathFormula):
            return "verify"
        return {Control: "control", Optimize: "optimize", Simulate: "simulate", SaveStrategy: "save",
                LoadStrategy: "load", Estimate: "estimate"}[type(f)]


@dataclass(frozen=True)
class QueryFile:
    queries: tuple[Query, ...] = field(default=())
