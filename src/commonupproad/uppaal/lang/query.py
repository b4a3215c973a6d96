"""The query grammar of the UPPAAL language, on the same lexer and expression grammar as declarations.

    [strategy NAME =] ( control: PATH | PATH | (minE|maxE)(EXPR) [<=EXPR] [{..}->{..}] : <> EXPR
                      | E[<=T; N] (max|min: EXPR) | loadStrategy [{..}->{..}] ("file") ) [under NAME]
    saveStrategy("file", NAME)
    simulate [<= EXPR [; RUNS]] {EXPR, ...} [under NAME]
    PATH := A[] EXPR | A<> EXPR | E[] EXPR | E<> EXPR | A[ EXPR U EXPR ] | E[ EXPR U EXPR ]

State properties are the side-effect-free part of UPPAAL's expressions, parsed by the declaration
grammar (:class:`~commonupproad.uppaal.lang.parser.Parser`) into the same syntax tree
(:class:`~commonupproad.uppaal.lang.ast.Expr`), inside the query wrappers of
:mod:`~commonupproad.uppaal.lang.formula`.  Syntax errors raise :class:`QuerySyntaxError` with
line:column and a caret.
"""
from __future__ import annotations

import math
import re
from typing import Optional

from ...errors import InputError
from ...nesting import MAX_TREE_DEPTH, nesting_message, tree_depth
from . import formula as A
from .ast import Expr, Node, iter_exprs
from .lexer import Token
from .parser import ParseError, Parser

#: words that start or join the parts of a query (identifiers elsewhere; ``A``, ``E`` and ``U`` may also
#: name variables inside a state property)
QUERY_WORDS = frozenset({"A", "E", "U", "control", "strategy", "under", "minE", "maxE", "simulate",
                         "saveStrategy", "loadStrategy"})
_NOT_NAMES = QUERY_WORDS - {"A", "E", "U"}
_BINARY = frozenset({"||", "&&", "imply", "==", "!=", "<", "<=", ">", ">=", "+", "-", "*", "/", "%"})


class QuerySyntaxError(InputError):
    """A query that does not parse: ``query LINE:COL: message`` (one line) and :meth:`caret`."""

    def __init__(self, message: str, text: str, line: int, column: int, line_offset: int = 0):
        self.text = text
        lines = text.split("\n")
        self.source_line = lines[line - 1] if 0 < line <= len(lines) else ""
        self.line, self.column = line + line_offset, max(1, column)
        self.message = message
        super().__init__(f"query {self.line}:{self.column}: {message}")

    def caret(self) -> str:
        """The offending line and a caret under the column."""
        return f"{self.source_line}\n{' ' * (self.column - 1)}^"


def _found(tok: Token) -> str:
    return "end of query" if tok.kind == "eof" else repr(tok.text)


class QueryParser(Parser):
    """Queries on top of the declaration parser: its tokens, its expression grammar."""

    def __init__(self, text: str, line_offset: int = 0):
        super().__init__(text)
        self.text = text
        self.line_offset = line_offset  # the query's first line in its file, minus one

    def error(self, message: str, tok: Optional[Token] = None):
        tok = tok or self.tok
        raise ParseError(f"{message}, found {_found(tok)}", tok.line, tok.col)

    def word(self, text: str) -> Optional[Token]:
        """Accept the identifier or operator ``text``."""
        return self.accept(text)

    def need(self, text: str) -> Token:
        t = self.accept(text)
        if t is None:
            self.error(f"expected {text!r}")
        return t

    def diamond(self) -> bool:
        """``<>`` (two adjacent tokens of the C lexer)."""
        t, n = self.tok, self.peek()
        if t.kind == "op" and t.text == "<" and n.kind == "op" and n.text == ">" and \
                n.line == t.line and n.col == t.col + 1:
            self.next()
            self.next()
            return True
        return False

    def need_diamond(self) -> None:
        if not self.diamond():
            self.error("expected '<>'")

    def name(self) -> str:
        t = self.tok
        if t.kind != "id" or t.text in QUERY_WORDS:
            self.error("expected a name")
        self.next()
        return t.text

    # ------------------------------------------------------------------ queries
    def query(self, line_offset: int) -> A.Query:
        name = None
        if self.word("strategy"):
            name = self.name()
            self.need("=")
        formula = self.formula()
        under = None
        if self.word("under"):
            under = self.name()
        if self.tok.kind != "eof":
            self.error("expected the end of the query")
        if name is not None and isinstance(formula, (A.PathFormula, A.Simulate, A.SaveStrategy)):
            self.error("only control:, minE/maxE and loadStrategy queries define a strategy", self.toks[0])
        return A.Query(formula, name, under, self.text.strip(), 1 + line_offset)

    def formula(self) -> A.Formula:
        if self.word("control"):
            self.need(":")
            return A.Control(self.path())
        if self.at("minE", "maxE"):
            return self.optimize()
        if self.word("simulate"):
            return self.simulate()
        if self.word("saveStrategy"):
            self.need("(")
            path = self.string()
            self.need(",")
            strategy = self.name()
            self.need(")")
            return A.SaveStrategy(path, strategy)
        if self.word("loadStrategy"):
            discrete, continuous = self.observation() if self.at("{") else ((), ())
            self.need("(")
            path = self.string()
            self.need(")")
            return A.LoadStrategy(path, discrete, continuous)
        if self.at("E") and self.peek().text == "[" and self.peek(2).text in ("<=", "#"):
            return self.estimate()
        if self.at("A", "E"):
            return self.path()
        self.error("expected a query (A[], A<>, E[], E<>, control:, minE, maxE, simulate, ...)")

    def path(self) -> A.PathFormula:
        q = self.tok
        if not self.accept("A", "E"):
            self.error("expected 'A' or 'E'")
        if self.diamond():
            return A.PathFormula(q.text, "<>", self.expr())
        if self.accept("["):
            if self.accept("]"):
                return A.PathFormula(q.text, "[]", self.expr())
            left = self.expr()
            self.need("U")
            right = self.expr()
            self.need("]")
            return A.PathFormula(q.text, "U", left, right)
        self.error("expected '[]', '<>' or '[ ... U ... ]'")

    def optimize(self) -> A.Optimize:
        minimize = self.next().text == "minE"
        self.need("(")
        objective = self.expr()
        self.need(")")
        self.need("[")
        steps = self.accept("#") is not None
        self.need("<=")
        bound = self.expr()
        self.need("]")
        discrete, continuous, observed = (), (), False
        if self.at("{"):
            discrete, continuous = self.observation()
            observed = True
        self.need(":")
        self.need_diamond()
        return A.Optimize(minimize, objective, bound, self.expr(), discrete, continuous, observed, steps)

    def estimate(self) -> A.Estimate:
        """``E[<=T; N] (max: expr)`` / ``E[#<=T; N] (min: expr)``: a statistical estimate over N runs."""
        self.need("E")
        steps, bound, runs = self.run_bound()
        self.need("(")
        agg = self.tok.text
        if not self.accept("max", "min"):
            self.error("expected 'max' or 'min'")
        self.need(":")
        e = self.expr()
        self.need(")")
        return A.Estimate(agg, e, bound, runs, steps)

    def observation(self) -> tuple[tuple[A.Expr, ...], tuple[A.Expr, ...]]:
        discrete = self.brace_list()
        self.need("->")
        return discrete, self.brace_list()

    def brace_list(self) -> tuple[A.Expr, ...]:
        self.need("{")
        items = []
        if not self.at("}"):
            items.append(self.expr())
            while self.accept(","):
                items.append(self.expr())
        self.need("}")
        return tuple(items)

    def simulate(self) -> A.Simulate:
        runs_first = None
        if self.tok.kind == "int":  # the older form: simulate N [<=T] {...}
            runs_first = int(self.next().text)
        _, bound, runs = self.run_bound()
        return A.Simulate(bound, runs_first if runs_first is not None else runs, self.brace_list())

    def run_bound(self) -> tuple[bool, A.Expr, int]:
        """``[<=T]``, ``[#<=T]`` or ``[<=T; N]``: (bound counts steps, bound, runs)."""
        self.need("[")
        steps = self.accept("#") is not None
        self.need("<=")
        bound = self.expr()
        runs = 1
        if self.accept(";"):
            if self.tok.kind != "int":
                self.error("expected the number of runs")
            runs = int(self.next().text)
        self.need("]")
        return steps, bound, runs

    def string(self) -> str:
        if self.tok.kind != "string":
            self.error("expected a string")
        t = self.next()
        return bytes(t.text[1:-1], "utf-8").decode("unicode_escape")

    # -------------------------------------------------------------- expressions
    def expr(self) -> A.Expr:
        """One state property: the declaration grammar's conditional expression (untyped until checked)."""
        e = self._nest(self.parse_ternary)
        if tree_depth(e, _expr_children) > MAX_TREE_DEPTH:
            raise ParseError(nesting_message(MAX_TREE_DEPTH, "query syntax tree"), e.line, e.col)
        return state_property(e, self.line_offset)


def _expr_children(e):
    return [a for a in e.args if isinstance(a, Node)] if isinstance(e, Expr) else []


def _fail(e: Expr, message: str):
    raise ParseError(message, e.line, e.col)


def state_property(e: Expr, line_offset: int = 0) -> Expr:
    """``e`` as a state property: the side-effect-free part of the expression grammar (ParseError at the
    first construct a state property cannot hold), its lines moved by ``line_offset`` (the query's first
    line in its file, minus one)."""
    for x in iter_exprs(e):
        _allowed(x)
        x.line += line_offset
    return e


def _allowed(e: Expr) -> None:
    k = e.kind
    if k == "int":
        if not abs(e.value) < 2 ** 63:
            _fail(e, f"the constant {e.value} is out of range (at most 2^63 in magnitude, finite)")
    elif k == "double":
        if not (math.isfinite(e.value) and abs(e.value) < 2 ** 63):
            _fail(e, "the constant is out of range (at most 2^63 in magnitude, finite)")
    elif k in ("id", "call"):
        if e.value in _NOT_NAMES:
            _fail(e, f"expected an expression, found {e.value!r}")
    elif k in ("bool", "index", "member", "ternary"):
        pass
    elif k == "unary" and e.op in ("!", "-", "+"):
        pass
    elif k == "binary" and e.op in _BINARY:
        pass
    elif k in ("assign", "prefix", "postfix"):
        _fail(e, f"'{e.op}' changes the state: a query's expressions have no side effects")
    elif k == "quant":
        _fail(e, f"'{e.op}' is not supported in queries")
    elif k == "deriv":
        _fail(e, "a derivative (x') is not a state property")
    elif k == "string":
        _fail(e, "a string is not a state property")
    else:
        _fail(e, f"operator '{e.op or k}' is not supported in queries")


# ------------------------------------------------------------------------ entry points
def _parse(text: str, line_offset: int, run):
    try:
        p = QueryParser(text, line_offset)
        return run(p)
    except ParseError as err:
        raise QuerySyntaxError(err.message, text, err.line, err.col, line_offset) from None


def parse_query(text: str, line: int = 1) -> A.Query:
    """Parse one query; raise QuerySyntaxError (line:column, caret) on bad syntax."""
    def run(p: QueryParser):
        if p.tok.kind == "eof":
            raise ParseError("empty query", 1, 1)
        return p.query(line - 1)
    return _parse(text, line - 1, run)


def parse_expression(text: str) -> A.Expr:
    """Parse one state property."""
    def run(p: QueryParser):
        e = p.expr()
        if p.tok.kind != "eof":
            p.error("expected the end of the expression")
        return e
    return _parse(text, 0, run)


def parse_query_file(text: str) -> A.QueryFile:
    """A verifyta ``.q`` file: one query per line; blank lines and comments are skipped.

    A line ending inside parentheses, brackets or braces continues on the next one.
    """
    stripped = re.sub(r"/\*.*?\*/", lambda m: re.sub(r"[^\n]", " ", m.group()), text, flags=re.DOTALL)
    lines = stripped.split("\n")
    queries, buf, start, depth = [], [], 0, 0
    for n, raw in enumerate(lines, start=1):
        line = raw.split("//", 1)[0] if '"' not in raw else raw
        if not buf:
            if not line.strip():
                continue
            start = n
        buf.append(line)
        depth += sum(line.count(c) for c in "([{") - sum(line.count(c) for c in ")]}")
        if depth <= 0:
            queries.append(parse_query("\n".join(buf), start))
            buf, depth = [], 0
    if buf:
        queries.append(parse_query("\n".join(buf), start))
    return A.QueryFile(tuple(queries))
