"""Syntax tree of UPPAAL declarations, statements, expressions and the state properties of queries.

One tree for all of them: the parser builds it, the checker (:mod:`.checker`) fills each expression's
``type`` once (a :class:`~.types.Type`: int with its range, bool, double, clock, channel, array and struct
shapes, a function's return type), each declaration's ``declared`` type and each type name's ``resolved``
type, and the evaluator, the network builder and the query layer read those types.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, is_dataclass
from typing import Any, Iterator, Optional

from .types import Type


@dataclass
class Node:
    #: the position in the parsed text (1-based; a query's lines count from its file's first line); two
    #: trees are equal when their structure is, wherever they were written
    line: int = field(compare=False)
    col: int = field(compare=False)

    @property
    def pos(self) -> tuple[int, int]:
        return (self.line, self.col)


@dataclass
class Expr(Node):
    # kinds: int double bool string id call index member unary binary assign ternary
    #        postfix prefix deriv quant initlist comma
    # value: the literal (int double bool string), the name (id, call: also op), the field (member),
    #        the bound variable (quant: (name, TypeSpec, line, col)); args: the operands in order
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
    #: the type this names (prefixes applied, no array dimensions), set by the checker
    resolved: Optional[Type] = field(default=None, compare=False, repr=False)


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
    #: the declared type with its array dimensions, set by the checker
    declared: Optional[Type] = field(default=None, compare=False, repr=False)


@dataclass
class TypedefDecl(Node):
    type: TypeSpec
    name: str
    dims: list = field(default_factory=list)
    #: the defined type with its array dimensions, set by the checker
    declared: Optional[Type] = field(default=None, compare=False, repr=False)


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
        elif is_dataclass(n) and not isinstance(n, (type, Type)):
            if isinstance(n, Expr):
                stack.extend(reversed(n.args))
                if isinstance(n.value, tuple):  # a quantifier's bound variable: (name, TypeSpec, line, col)
                    stack.append(n.value)
            else:
                stack.extend(reversed([getattr(n, f.name) for f in fields(n)]))


def dotted(e: Expr) -> Optional[str]:
    """``a.b.c`` for a name or a chain of field accesses on a name (how queries name process members and
    the paper's ``dStateEgo.detection.collide``), None for anything else."""
    parts = []
    while e.kind == "member":
        parts.append(e.value)
        e = e.args[0]
    if e.kind != "id":
        return None
    parts.append(e.value)
    return ".".join(reversed(parts))


# -- building trees in code (positions 0:0) --------------------------------------------------------------
def num(value) -> Expr:
    """An int or double literal."""
    return Expr(0, 0, "double" if isinstance(value, float) else "int", value=value)


def boolean(value: bool) -> Expr:
    return Expr(0, 0, "bool", value=bool(value))


def name(text: str) -> Expr:
    """A name; ``a.b`` is the field access ``b`` on ``a``."""
    head, *rest = text.split(".")
    e = Expr(0, 0, "id", value=head)
    for part in rest:
        e = Expr(0, 0, "member", ".", [e], part)
    return e


def call(function: str, *args: Expr) -> Expr:
    return Expr(0, 0, "call", function, list(args), function)


def index(target: Expr, i: Expr) -> Expr:
    return Expr(0, 0, "index", "[]", [target, i])


def member(target: Expr, field_name: str) -> Expr:
    return Expr(0, 0, "member", ".", [target], field_name)


def unary(op: str, operand: Expr) -> Expr:
    return Expr(0, 0, "unary", op, [operand])


def binary(op: str, left: Expr, right: Expr) -> Expr:
    return Expr(0, 0, "binary", op, [left, right])


def conditional(condition: Expr, then: Expr, otherwise: Expr) -> Expr:
    return Expr(0, 0, "ternary", "?", [condition, then, otherwise])
