"""Syntax tree of UPPAAL declarations, statements, expressions and the state properties of queries.

One tree for all of them: the parser builds it, the checker (:mod:`.checker`) fills each expression's
``type`` once (a :class:`~.types.Type`: int with its range, bool, double, clock, channel, array and struct
shapes, a function's return type), and the evaluator and the query layers read those types.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, is_dataclass
from typing import Any, Iterator, Optional

from .types import Type


@dataclass
class Node:
    line: int
    col: int


@dataclass
class Expr(Node):
    # kinds: int double bool id call index member unary binary assign ternary
    #        postfix prefix deriv quant initlist comma
    kind: str
    op: str = ""
    args: list = field(default_factory=list)
    value: Any = None
    #: the expression's type, set once by the checker (None until the expression has been checked)
    type: Optional[Type] = field(default=None, compare=False, repr=False)


@dataclass
class TypeSpec(Node):
    base: str  # int bool double clock chan void struct name scalar
    prefixes: tuple = ()  # subset of const urgent broadcast meta hybrid
    range: Optional[tuple] = None  # (lo Expr, hi Expr) for int[..]
    size: Optional[Expr] = None  # scalar[n]
    fields: list = field(default_factory=list)  # struct fields: list[VarDecl]
    name: str = ""  # for base == 'name'


@dataclass
class Dim(Node):
    """One array dimension: an expression or a type (``int a[id_t]``)."""

    expr: Optional[Expr] = None
    type: Optional[TypeSpec] = None


@dataclass
class VarDecl(Node):
    type: TypeSpec
    name: str
    dims: list = field(default_factory=list)  # list[Dim]
    init: Optional[Expr] = None
    ref: bool = False


@dataclass
class TypedefDecl(Node):
    type: TypeSpec
    name: str
    dims: list = field(default_factory=list)


@dataclass
class FuncDecl(Node):
    ret: TypeSpec
    name: str
    params: list  # list[VarDecl]
    body: "Stmt"


@dataclass
class Instantiation(Node):
    name: str
    template: str
    args: list
    params: list = field(default_factory=list)  # partial instantiation P(const int i) = T(i)


@dataclass
class SystemDecl(Node):
    names: list  # list of (name, line, col)


@dataclass
class Stmt(Node):
    # kinds: block expr if for forrange while do return empty decl break continue
    kind: str
    expr: Optional[Expr] = None
    body: list = field(default_factory=list)
    extra: Any = None


def iter_exprs(node) -> Iterator[Expr]:
    """Every expression in ``node`` (a declaration, statement, expression, or a list or tuple of them),
    parents before their children."""
    stack = [node]
    while stack:
        n = stack.pop()
        if isinstance(n, Expr):
            yield n
        if isinstance(n, (list, tuple)):
            stack.extend(reversed(n))
        elif is_dataclass(n) and not isinstance(n, type):
            if isinstance(n, Expr):
                stack.extend(reversed(n.args))
                if isinstance(n.value, tuple):  # a quantifier's bound variable: (name, TypeSpec, line, col)
                    stack.append(n.value)
            else:
                stack.extend(reversed([getattr(n, f.name) for f in fields(n)]))
