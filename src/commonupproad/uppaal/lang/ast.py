"""Syntax tree of UPPAAL declarations, statements and expressions."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional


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
