"""Recursive-descent parser for UPPAAL declarations and label expressions."""

from __future__ import annotations

from ...errors import Error
from .ast import (Dim, Node, Expr, FuncDecl, Instantiation, Stmt, SystemDecl, TypeSpec,
                  TypedefDecl, VarDecl)
from .lexer import LexError, Token, tokenize

BUILTIN_TYPE_NAMES = frozenset(
    ["int8_t", "uint8_t", "int16_t", "uint16_t", "int32_t", "uint32_t", "string"]
)
TYPE_PREFIXES = ("const", "urgent", "broadcast", "meta", "hybrid")
TYPE_KEYWORDS = ("int", "bool", "double", "clock", "chan", "void", "struct", "scalar")

ASSIGN_OPS = ("=", ":=", "+=", "-=", "*=", "/=", "%=", "&=", "|=", "^=", "<<=", ">>=")
# UPPAAL's precedence, lowest first: ?: , imply (left), or, and, not (prefix), then the C operators
# below (the keyword forms bind looser than their symbols: ``not a || b`` is ``!(a || b)``).
BINARY_LEVELS = [
    ("||",),
    ("&&",),
    ("|",),
    ("^",),
    ("&",),
    ("==", "!="),
    ("<", "<=", ">", ">="),
    ("<<", ">>"),
    ("+", "-"),
    ("*", "/", "%"),
]


from ...nesting import (MAX_NESTING, MAX_STATEMENT_NESTING, MAX_TREE_DEPTH,  # noqa: E402
                        ensure_recursion_headroom, nesting_message, tree_depth)

ensure_recursion_headroom()  # the checker and the evaluator recurse over statements as deep as accepted


class ParseError(Error):
    def __init__(self, message: str, line: int, col: int):
        super().__init__(message)
        self.message = message
        self.line = line
        self.col = col


def _tokens(text: str) -> list[Token]:
    try:
        return tokenize(text)
    except LexError as e:
        raise ParseError(e.message, e.line, e.col) from None


def _describe(tok: Token) -> str:
    return "end of text" if tok.kind == "eof" else f"'{tok.text}'"


class Parser:
    def __init__(self, text: str, type_names=()):
        self.toks = _tokens(text)
        self.i = 0
        self.type_names = set(BUILTIN_TYPE_NAMES) | set(type_names)
        self.depth = 0
        self.statements = 0

    def _nest(self, parse, *args):
        """``parse(*args)`` one nesting level deeper; ParseError beyond MAX_NESTING levels."""
        if self.depth >= MAX_NESTING:
            self.fail(nesting_message(MAX_NESTING))
        self.depth += 1
        try:
            return parse(*args)
        finally:
            self.depth -= 1

    # -- token helpers -------------------------------------------------
    @property
    def tok(self) -> Token:
        return self.toks[self.i]

    def peek(self, k: int = 1) -> Token:
        return self.toks[min(self.i + k, len(self.toks) - 1)]

    def at(self, *texts: str) -> bool:
        t = self.tok
        return t.kind in ("op", "kw", "id") and t.text in texts

    def next(self) -> Token:
        t = self.tok
        if t.kind != "eof":
            self.i += 1
        return t

    def accept(self, *texts: str):
        if self.at(*texts):
            return self.next()
        return None

    def expect(self, text: str, what: str = "") -> Token:
        if self.at(text):
            return self.next()
        self.fail(f"expected '{text}'{what} but found {_describe(self.tok)}")

    def expect_ident(self, what: str = "identifier") -> Token:
        if self.tok.kind == "id":
            return self.next()
        self.fail(f"expected {what} but found {_describe(self.tok)}")

    def fail(self, message: str, tok: Token | None = None):
        t = tok or self.tok
        raise ParseError(message, t.line, t.col)

    def expect_eof(self):
        if self.tok.kind != "eof":
            self.fail(f"unexpected {_describe(self.tok)}")

    # -- types -----------------------------------------------------------
    def starts_type(self) -> bool:
        t = self.tok
        if t.kind == "kw" and (t.text in TYPE_PREFIXES or t.text in TYPE_KEYWORDS):
            return True
        if t.kind == "id":
            if t.text in self.type_names:
                return True
            nt = self.peek()
            # "Foo bar" or "Foo &bar" is a declaration with an unknown type name
            if nt.kind == "id":
                return True
            if nt.kind == "op" and nt.text == "&" and self.peek(2).kind == "id" and \
                    self.peek(3).kind == "op" and self.peek(3).text in (",", ")", "["):
                return True
        return False

    def parse_type(self) -> TypeSpec:
        start = self.tok
        prefixes = []
        while self.tok.kind == "kw" and self.tok.text in TYPE_PREFIXES:
            p = self.next().text
            if p in prefixes:
                self.fail(f"duplicate type prefix '{p}'", start)
            prefixes.append(p)
        t = self.tok
        if t.kind == "kw" and t.text in TYPE_KEYWORDS:
            self.next()
            base = t.text
            ts = TypeSpec(t.line, t.col, base, tuple(prefixes))
            if base == "int" and self.at("["):
                self.next()
                lo = self.parse_expr(no_comma=True)
                self.expect(",", " in integer range")
                hi = self.parse_expr(no_comma=True)
                self.expect("]", " closing integer range")
                ts.range = (lo, hi)
            elif base == "scalar":
                self.expect("[")
                ts.size = self.parse_expr()
                self.expect("]")
            elif base == "struct":
                self.expect("{", " after 'struct'")
                while not self.at("}"):
                    if self.tok.kind == "eof":
                        self.fail("unterminated struct")
                    ftype = self.parse_type()
                    while True:
                        nt = self.expect_ident("field name")
                        dims = self.parse_dims()
                        ts.fields.append(VarDecl(nt.line, nt.col, ftype, nt.text, dims))
                        if not self.accept(","):
                            break
                    self.expect(";", " after struct field")
                self.expect("}")
            return ts
        if t.kind == "id":
            self.next()
            return TypeSpec(t.line, t.col, "name", tuple(prefixes), name=t.text)
        self.fail(f"expected a type but found {_describe(t)}")

    def parse_dims(self) -> list:
        dims = []
        while self.at("["):
            b = self.next()
            if self.tok.kind == "id" and self.tok.text in self.type_names and self.peek().text == "]":
                nt = self.next()
                dims.append(Dim(b.line, b.col, type=TypeSpec(nt.line, nt.col, "name", name=nt.text)))
            elif self.at("int", "scalar"):
                dims.append(Dim(b.line, b.col, type=self.parse_type()))
            else:
                dims.append(Dim(b.line, b.col, expr=self.parse_expr()))
            self.expect("]", " closing array dimension")
        return dims

    # -- declarations ------------------------------------------------------
    def parse_declarations(self, system: bool = False) -> list:
        decls = []
        while self.tok.kind != "eof":
            decls.extend(self.parse_declaration(system))
        return decls

    def parse_declaration(self, system: bool = False) -> list:
        t = self.tok
        if self.accept(";"):
            return []
        if self.at("typedef"):
            self.next()
            ts = self.parse_type()
            out = []
            while True:
                nt = self.expect_ident("type name")
                dims = self.parse_dims()
                self.type_names.add(nt.text)
                out.append(TypedefDecl(nt.line, nt.col, ts, nt.text, dims))
                if not self.accept(","):
                    break
            self.expect(";", " after typedef")
            return out
        if system and self.at("system"):
            self.next()
            names = []
            while True:
                nt = self.expect_ident("process name")
                names.append((nt.text, nt.line, nt.col))
                if not self.accept(",", "<"):
                    break
            self.expect(";", " after system line")
            return [SystemDecl(t.line, t.col, names)]
        if system and t.kind == "id" and t.text == "progress" and self.peek().text == "{":
            self.next()
            self.next()
            depth = 1
            while depth and self.tok.kind != "eof":
                x = self.next()
                depth += {"{": 1, "}": -1}.get(x.text, 0) if x.kind == "op" else 0
            return []
        if system and t.kind == "id" and self.peek().text in ("=", ":=") and self.peek(2).kind == "id" \
                and self.peek(3).text == "(":
            name = self.next()
            self.next()
            tmpl = self.next()
            args = self.parse_call_args()
            self.expect(";", " after process instantiation")
            return [Instantiation(name.line, name.col, name.text, tmpl.text, args)]
        if system and t.kind == "id" and self.peek().text == "(" and t.text not in self.type_names:
            # partial instantiation: P(const int i) = T(i);
            save = self.i
            name = self.next()
            self.next()
            params = [] if self.at(")") else self.parse_params()
            self.expect(")")
            if self.accept("=", ":="):
                tmpl = self.expect_ident("template name")
                args = self.parse_call_args()
                self.expect(";", " after process instantiation")
                return [Instantiation(name.line, name.col, name.text, tmpl.text, args, params)]
            self.i = save
        if not self.starts_type():
            self.fail(f"expected a declaration but found {_describe(t)}")
        ts = self.parse_type()
        if self.tok.kind == "id" and self.peek().text == "(":
            nt = self.next()
            self.next()
            params = [] if self.at(")") else self.parse_params()
            self.expect(")", " closing parameter list")
            if not self.at("{"):
                self.fail(f"expected '{{' to start body of function '{nt.text}' but found {_describe(self.tok)}")
            body = self.parse_block()
            return [FuncDecl(nt.line, nt.col, ts, nt.text, params, body)]
        out = self.parse_var_list(ts)
        self.expect(";", " after declaration")
        return out

    def parse_var_list(self, ts: TypeSpec) -> list:
        out = []
        while True:
            nt = self.expect_ident("variable name")
            dims = self.parse_dims()
            init = None
            if self.accept("=", ":="):
                init = self.parse_initialiser()
            out.append(VarDecl(nt.line, nt.col, ts, nt.text, dims, init))
            if not self.accept(","):
                break
        return out

    def parse_initialiser(self) -> Expr:
        if self.at("{"):
            b = self.next()
            items = []
            if not self.at("}"):
                while True:
                    # UPPAAL allows named field initialisers "name: value"
                    if self.tok.kind == "id" and self.peek().text == ":":
                        self.next()
                        self.next()
                    items.append(self.parse_initialiser())
                    if not self.accept(","):
                        break
            self.expect("}", " closing initialiser")
            return Expr(b.line, b.col, "initlist", args=items)
        return self.parse_expr(no_comma=True)

    def parse_params(self) -> list:
        params = []
        while True:
            ts = self.parse_type()
            ref = bool(self.accept("&"))
            nt = self.expect_ident("parameter name")
            dims = self.parse_dims()
            params.append(VarDecl(nt.line, nt.col, ts, nt.text, dims, ref=ref))
            if not self.accept(","):
                break
        return params

    def parse_parameter_list(self) -> list:
        """A template's <parameter> text: possibly empty comma-separated params."""
        if self.tok.kind == "eof":
            return []
        params = self.parse_params()
        self.expect_eof()
        return params

    # -- statements ----------------------------------------------------------
    def parse_block(self) -> Stmt:
        b = self.expect("{")
        body = []
        while not self.at("}"):
            if self.tok.kind == "eof":
                self.fail("unterminated block: expected '}'")
            body.append(self.parse_statement())
        self.next()
        return Stmt(b.line, b.col, "block", body=body)

    def parse_statement(self) -> Stmt:
        if self.statements >= MAX_STATEMENT_NESTING:
            self.fail(nesting_message(MAX_STATEMENT_NESTING, "statement"))
        self.statements += 1
        try:
            return self._parse_statement()
        finally:
            self.statements -= 1

    def _parse_statement(self) -> Stmt:
        t = self.tok
        if self.at("{"):
            return self.parse_block()
        if self.accept(";"):
            return Stmt(t.line, t.col, "empty")
        if self.accept("if"):
            self.expect("(", " after 'if'")
            cond = self.parse_expr()
            self.expect(")", " closing 'if' condition")
            then = self.parse_statement()
            other = self.parse_statement() if self.accept("else") else None
            return Stmt(t.line, t.col, "if", cond, [then], other)
        if self.accept("while"):
            self.expect("(", " after 'while'")
            cond = self.parse_expr()
            self.expect(")", " closing 'while' condition")
            return Stmt(t.line, t.col, "while", cond, [self.parse_statement()])
        if self.accept("do"):
            body = self.parse_statement()
            self.expect("while", " after 'do' body")
            self.expect("(")
            cond = self.parse_expr()
            self.expect(")")
            self.expect(";", " after 'do ... while'")
            return Stmt(t.line, t.col, "do", cond, [body])
        if self.accept("for"):
            self.expect("(", " after 'for'")
            if self.tok.kind == "id" and self.peek().text == ":":
                nt = self.next()
                self.next()
                ts = self.parse_type()
                self.expect(")")
                return Stmt(t.line, t.col, "forrange", None, [self.parse_statement()],
                            (nt.text, ts, nt.line, nt.col))
            init = None if self.at(";") else self.parse_expr()
            self.expect(";", " in 'for'")
            cond = None if self.at(";") else self.parse_expr()
            self.expect(";", " in 'for'")
            step = None if self.at(")") else self.parse_expr()
            self.expect(")", " closing 'for'")
            return Stmt(t.line, t.col, "for", cond, [self.parse_statement()], (init, step))
        if self.accept("return"):
            e = None if self.at(";") else self.parse_expr()
            self.expect(";", " after 'return'")
            return Stmt(t.line, t.col, "return", e)
        if self.at("break", "continue"):
            self.next()
            self.expect(";")
            return Stmt(t.line, t.col, t.text)
        if self.at("typedef") or self.starts_type():
            decls = self.parse_declaration()
            return Stmt(t.line, t.col, "decl", body=decls)
        e = self.parse_expr()
        self.expect(";", " after expression")
        return Stmt(t.line, t.col, "expr", e)

    # -- expressions -------------------------------------------------------------
    def parse_expr(self, no_comma: bool = False) -> Expr:
        return self._nest(self._parse_expr, no_comma)

    def _parse_expr(self, no_comma: bool = False) -> Expr:
        e = self.parse_assign()
        if no_comma or not self.at(","):
            return e
        items = [e]
        while self.accept(","):
            items.append(self.parse_assign())
        return Expr(e.line, e.col, "comma", args=items)

    def parse_assign(self) -> Expr:
        lhs = self.parse_ternary()
        if self.tok.kind == "op" and self.tok.text in ASSIGN_OPS:
            op = self.next()
            rhs = self._nest(self.parse_assign)
            return Expr(op.line, op.col, "assign", "=" if op.text == ":=" else op.text, [lhs, rhs])
        return lhs

    def parse_ternary(self) -> Expr:
        cond = self.parse_imply()
        if self.at("?"):
            q = self.next()
            a = self._nest(self.parse_assign)
            self.expect(":", " in conditional expression")
            b = self._nest(self.parse_assign)
            return Expr(q.line, q.col, "ternary", "?", [cond, a, b])
        return cond

    def _keyword_chain(self, word: str, op: str, operand) -> Expr:
        lhs = operand()
        while self.tok.kind == "kw" and self.tok.text == word:
            t = self.next()
            lhs = Expr(t.line, t.col, "binary", op, [lhs, operand()])
        return lhs

    def parse_imply(self) -> Expr:
        return self._keyword_chain("imply", "imply", self.parse_or)

    def parse_or(self) -> Expr:
        return self._keyword_chain("or", "||", self.parse_and)

    def parse_and(self) -> Expr:
        return self._keyword_chain("and", "&&", self.parse_not)

    def parse_not(self) -> Expr:
        t = self.tok
        if t.kind == "kw" and t.text == "not":
            self.next()
            return Expr(t.line, t.col, "unary", "!", [self._nest(self.parse_not)])
        return self.parse_binary(0)

    def parse_binary(self, level: int) -> Expr:
        if level >= len(BINARY_LEVELS):
            return self.parse_unary()
        ops = BINARY_LEVELS[level]
        lhs = self.parse_binary(level + 1)
        while self.tok.kind == "op" and self.tok.text in ops:
            op = self.next()
            rhs = self.parse_binary(level + 1)
            lhs = Expr(op.line, op.col, "binary", op.text, [lhs, rhs])
        return lhs

    def parse_unary(self) -> Expr:
        t = self.tok
        if t.kind == "op" and t.text in ("!", "-", "+", "~"):
            self.next()
            return Expr(t.line, t.col, "unary", t.text, [self._nest(self.parse_unary)])
        if t.kind == "op" and t.text in ("++", "--"):
            self.next()
            return Expr(t.line, t.col, "prefix", t.text, [self._nest(self.parse_unary)])
        if t.kind == "kw" and t.text in ("forall", "exists", "sum"):
            self.next()
            self.expect("(", f" after '{t.text}'")
            nt = self.expect_ident("bound variable")
            self.expect(":", " after bound variable")
            ts = self.parse_type()
            self.expect(")")
            body = self._nest(self.parse_ternary)
            return Expr(t.line, t.col, "quant", t.text, [body], (nt.text, ts, nt.line, nt.col))
        return self.parse_postfix()

    def parse_call_args(self) -> list:
        self.expect("(")
        args = []
        if not self.at(")"):
            while True:
                args.append(self.parse_assign())
                if not self.accept(","):
                    break
        self.expect(")", " closing argument list")
        return args

    def parse_postfix(self) -> Expr:
        e = self.parse_primary()
        while True:
            t = self.tok
            if t.kind != "op":
                break
            if t.text == "[":
                self.next()
                idx = self.parse_expr()
                self.expect("]", " closing index")
                e = Expr(t.line, t.col, "index", "[]", [e, idx])
            elif t.text == ".":
                self.next()
                nt = self.tok
                if nt.kind not in ("id", "kw"):
                    self.fail(f"expected field name after '.' but found {_describe(nt)}")
                self.next()
                e = Expr(nt.line, nt.col, "member", ".", [e], nt.text)
            elif t.text == "(" and e.kind == "id":
                args = self.parse_call_args()
                e = Expr(e.line, e.col, "call", e.value, args, e.value)
            elif t.text in ("++", "--"):
                self.next()
                e = Expr(t.line, t.col, "postfix", t.text, [e])
            elif t.text == "'":
                self.next()
                e = Expr(t.line, t.col, "deriv", "'", [e])
            else:
                break
        return e

    def parse_primary(self) -> Expr:
        t = self.tok
        if t.kind == "int":
            self.next()
            return Expr(t.line, t.col, "int", value=int(t.text))
        if t.kind == "double":
            self.next()
            return Expr(t.line, t.col, "double", value=float(t.text))
        if t.kind == "string":
            self.next()
            return Expr(t.line, t.col, "string", value=t.text[1:-1])
        if t.kind == "kw" and t.text in ("true", "false"):
            self.next()
            return Expr(t.line, t.col, "bool", value=t.text == "true")
        if t.kind == "id":
            self.next()
            return Expr(t.line, t.col, "id", value=t.text)
        if self.at("("):
            self.next()
            e = self.parse_expr()
            self.expect(")", " closing parenthesis")
            return e
        self.fail(f"expected an expression but found {_describe(t)}")


# -- convenience entry points ------------------------------------------------------

def _children(node):
    if isinstance(node, (list, tuple)):
        return [c for c in node if isinstance(c, (Node, list, tuple))]
    if isinstance(node, Node):
        return [v for v in vars(node).values() if isinstance(v, (Node, list, tuple))]
    return []


def _check_depth(tree, p: "Parser"):
    """Operator chains nest the syntax tree without nesting the text: the checker and the evaluator
    recurse over the tree, so its depth is bounded too."""
    if tree_depth(tree, _children) > MAX_TREE_DEPTH:
        t = p.toks[0] if p.toks else None
        raise ParseError(nesting_message(MAX_TREE_DEPTH, "syntax tree"), t.line if t else 1, t.col if t else 1)
    return tree


def parse_declarations(text: str, type_names=(), system: bool = False):
    """Parse declarations; returns (decls, type_names_after).  Every call gives fresh, untyped trees: the
    checker parses a model's texts once and types those trees, which the evaluator compiles."""
    p = Parser(text, type_names)
    decls = p.parse_declarations(system)
    _check_depth(decls, p)
    return decls, set(p.type_names)


def parse_expression(text: str, type_names=()) -> Expr | None:
    """Parse one (possibly comma-separated) expression; None for empty text."""
    p = Parser(text, type_names)
    if p.tok.kind == "eof":
        return None
    e = p.parse_expr()
    p.expect_eof()
    return _check_depth(e, p)


def parse_expression_list(text: str, type_names=()) -> list:
    p = Parser(text, type_names)
    if p.tok.kind == "eof":
        return []
    items = [p.parse_assign()]
    while p.accept(","):
        items.append(p.parse_assign())
    p.expect_eof()
    return _check_depth(items, p)


def parse_sync(text: str, type_names=()):
    """``chan!`` / ``chan?``; returns (Expr, direction) or None when empty."""
    p = Parser(text, type_names)
    if p.tok.kind == "eof":
        return None
    e = p.parse_postfix()
    d = p.tok
    if not p.at("!", "?"):
        p.fail(f"expected '!' or '?' after channel but found {_describe(d)}")
    p.next()
    p.expect_eof()
    return e, d.text


def parse_select(text: str, type_names=()) -> list:
    """``i : T, j : U``; returns list of (name, TypeSpec, line, col)."""
    p = Parser(text, type_names)
    out = []
    if p.tok.kind == "eof":
        return out
    while True:
        nt = p.expect_ident("select variable")
        p.expect(":", " after select variable")
        ts = p.parse_type()
        out.append((nt.text, ts, nt.line, nt.col))
        if not p.accept(","):
            break
    p.expect_eof()
    return out


def parse_parameters(text: str, type_names=()) -> list:
    return Parser(text, type_names).parse_parameter_list()


def parse_rate(text: str, type_names=()):
    """exponentialrate: ``e`` or ``e : f``; returns list of Exprs."""
    p = Parser(text, type_names)
    if p.tok.kind == "eof":
        return []
    out = [p.parse_expr()]
    if p.accept(":"):
        out.append(p.parse_expr())
    p.expect_eof()
    return out
