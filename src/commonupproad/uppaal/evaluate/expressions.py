"""Compile UPPAAL expressions (the checker's AST) into Python expression source, statically typed.

Integer semantics: results of ``+ - *`` and unary ``-`` are exact Python ints marked *unchecked*;
they are checked against 32 bits where the value is observed (stored, compared, divided, converted,
passed, indexed). Because these operations are exact modulo 2**32, a program that raises no
overflow error computes what UPPAAL's 32-bit arithmetic computes. Division and remainder
truncate toward zero as in C; stores check the declared range (plain ``int`` is [-32768,32767]).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional

from ..lang.ast import Expr, TypeSpec
from .analysis import effects
from .runtime import BUILTINS, INT32_MAX, INT32_MIN, RANDOM, EvaluationError
from .values import BOOL, DOUBLE, INT, INT32, VT, vt_of


@dataclass
class R:
    """A compiled expression: Python source, static type, whether an int may exceed 32 bits."""

    code: str
    t: VT
    unchecked: bool = False
    atom: bool = False  # a name or literal: safe to repeat
    value: object = None  # known constant value (literals, constants)


def copy_code(t: VT, code: str) -> str:
    """Source of a deep copy of the aggregate ``code`` of type ``t`` (a slice when its elements are
    scalars)."""
    flat = (t.kind == "array" and t.elem.scalar) or (t.kind == "struct" and all(ft.scalar for _, ft in t.fields))
    return f"({code})[:]" if flat else f"_copy({code})"


@dataclass
class Sym:
    """A name in scope. kinds: const gvar local boxed sref func chan inline (types are the checker's)."""

    kind: str
    py: str = ""
    t: VT = INT
    value: object = None
    params: list = field(default_factory=list)  # func: [(name, VT, ref)]
    inline: object = None  # func: (return expression, declaration scope) of a one-expression function
    pure: bool = False  # func: writes no global and no reference parameter, calls only pure functions
    nocopy: frozenset = frozenset()  # func: aggregate value parameters it never writes (passed uncopied)
    decl: object = None  # func: its declaration (FuncDecl) and scope, for later analyses
    decl_scope: object = None


class Scope:
    def __init__(self, parent: Optional["Scope"] = None):
        self.parent = parent
        self.names: dict[str, Sym] = {}

    def lookup(self, name: str) -> Optional[Sym]:
        s = self
        while s is not None:
            if name in s.names:
                return s.names[name]
            s = s.parent
        return None


def err(node, message: str):
    raise EvaluationError(message, getattr(node, "line", 0), getattr(node, "col", 0))


def declared(node) -> VT:
    """The value type of a declaration (``VarDecl``/``TypedefDecl``: its ``declared`` type) or of a type name
    (``TypeSpec``: its ``resolved`` type), as the checker typed it."""
    t = node.resolved if isinstance(node, TypeSpec) else node.declared
    if t is None:
        err(node, f"internal error: the declaration of '{getattr(node, 'name', '') or 'a type'}' was not "
                  "typed by the checker")
    return vt_of(t, node)


def pos_of(node) -> str:
    return f"'{node.line}:{node.col}'"


def literal(v, t: VT) -> str:
    if t.kind in ("double", "clock"):
        v = float(v)
        if v != v:
            return "_NAN"
        if v in (math.inf, -math.inf):
            return "_INF" if v > 0 else "(-_INF)"
        return repr(v)
    if t.kind == "bool":
        return "True" if v else "False"
    return repr(int(v)) if v >= 0 else f"({int(v)})"


_CMP = ("<", "<=", ">", ">=", "==", "!=")


def checked_kind(e) -> str:
    """'i' when the checker typed ``e`` int or bool, 'd' when double or clock, '' otherwise: whether the
    code computes with ints or doubles is the checker's type of the node."""
    k = e.type.kind
    if k in ("int", "bool"):
        return "i"
    if k in ("double", "clock"):
        return "d"
    return ""


def returned(t: VT) -> VT:
    """The type of a function's result: a return value is no variable, so an int result is only held
    to 32 bits (not to the declared return range) and a bool result is the truth of the value."""
    return INT32 if t.kind == "int" else t


class ExprCompiler:
    """Expression compilation inside one generated Python function (temps, written globals)."""

    def __init__(self, const_only: bool = False):
        self.ntemp = 0
        self.globals_written: set[str] = set()
        self.const_only = const_only

    def temp(self, prefix: str = "_t") -> str:
        self.ntemp += 1
        return f"{prefix}{self.ntemp}"

    # -------------------------------------------------------------------- helpers
    def need(self, r: R, pos: str) -> str:
        """The code of ``r`` with int values checked to fit 32 bits."""
        if r.unchecked:
            return f"_i32({r.code}, {pos})"
        return r.code

    def truth(self, r: R, node) -> str:
        if not r.t.scalar:
            err(node, f"a {r.t.describe()} value is not a condition")
        return self.need(r, pos_of(node))

    def conv(self, r: R, t: VT, node) -> str:
        """Code storing ``r`` into a location of type ``t`` (range checks, int -> double, copies)."""
        p = pos_of(node)
        if t.kind in ("void", "chan"):
            err(node, f"cannot store a value of type {t.kind}")
        if not t.compatible(r.t):
            err(node, f"cannot convert {r.t.describe()} to {t.describe()}")
        if t.kind in ("double", "clock"):
            if r.t.numeric_kind == "d":
                return r.code
            if r.value is not None:
                return literal(r.value, DOUBLE)
            return f"float({self.need(r, p)})"
        if t.kind in ("int", "bool"):
            lo, hi = (0, 1) if t.kind == "bool" else (t.lo, t.hi)
            if r.value is not None:
                v = int(r.value)
                return literal(v, t) if lo <= v <= hi else f"_rerr({v}, {lo}, {hi}, {p})"
            if r.t.kind == "bool" and lo <= 0 and 1 <= hi:
                return r.code if t.kind == "bool" else f"(1 if {r.code} else 0)"
            if r.t.kind == "int" and not r.unchecked and lo <= r.t.lo and r.t.hi <= hi:
                return f"(True if {r.code} else False)" if t.kind == "bool" else r.code
            if t.kind == "bool":
                return f"_tobool({r.code}, {p})"
            if r.atom:
                return f"({r.code} if {lo} <= {r.code} <= {hi} else _rerr({r.code}, {lo}, {hi}, {p}))"
            tv = self.temp()
            return f"({tv} if {lo} <= ({tv} := {r.code}) <= {hi} else _rerr({tv}, {lo}, {hi}, {p}))"
        # aggregates
        if t.shape_equal(r.t):
            return copy_code(t, r.code)
        return f"_checkv({self.type_ref(t)}, {r.code}, {p})"

    def type_ref(self, t: VT) -> str:  # pragma: no cover - overridden by the module compiler
        raise NotImplementedError

    # ---------------------------------------------------------------- expressions
    def expr(self, e: Expr, scope: Scope) -> R:
        if e.type is None:
            err(e, f"internal error: a '{e.kind}' expression the checker did not type")
        k = e.kind
        m = getattr(self, "x_" + k, None)
        if m is None:
            err(e, f"'{k}' expressions cannot be evaluated")
        return m(e, scope)

    def x_int(self, e, scope):
        if e.value > INT32_MAX:
            err(e, f"integer literal {e.value} does not fit in 32 bits")
        return R(literal(e.value, INT32), VT("int", e.value, e.value), atom=True, value=e.value)

    def x_double(self, e, scope):
        return R(literal(e.value, DOUBLE), DOUBLE, atom=True, value=e.value)

    def x_bool(self, e, scope):
        return R(literal(e.value, BOOL), BOOL, atom=True, value=e.value)

    def x_string(self, e, scope):
        err(e, "string values cannot be evaluated")

    def x_deriv(self, e, scope):
        err(e, "clock rates (x') cannot be evaluated")

    def x_id(self, e, scope):
        name = e.value
        s = scope.lookup(name)
        if s is None:
            err(e, f"unknown identifier '{name}'")
        if s.kind == "const":
            if s.t.scalar:
                return R(literal(s.value, s.t), s.t, atom=True, value=s.value)
            return R(s.py, s.t, atom=True)
        if self.const_only:
            err(e, f"'{name}' is not a constant")
        if s.kind in ("gvar", "local"):
            return R(s.py, s.t, atom=True)
        if s.kind == "boxed":
            return R(f"{s.py}[0]", s.t)
        if s.kind == "sref":
            return R(f"{s.py}_c[{s.py}_k]", s.t)
        if s.kind == "inline":  # a parameter of an inlined call: the argument, evaluated once
            st = s.value
            if st["atom"]:
                return R(st["code"], s.t, atom=True, value=st["const"])
            if not st["used"]:
                st["used"] = True
                return R(f"({s.py} := {st['code']})", s.t)
            return R(s.py, s.t, atom=True)
        if s.kind == "func":
            err(e, f"function '{name}' used as a value")
        err(e, f"'{name}' ({s.kind}) cannot be evaluated")

    def index_key(self, idx: R, n: int, node) -> str:
        """Code of a bounds-checked index in [0, n)."""
        if idx.t.numeric_kind != "i":
            err(node, "array index must be an integer")
        if idx.value is not None:  # a constant out of bounds fails when (and only if) it is evaluated
            v = int(idx.value)
            return str(v) if 0 <= v < n else f"_ixerr({v}, {n}, {pos_of(node)})"
        code = self.need(idx, pos_of(node))
        if idx.t.kind == "int" and not idx.unchecked and 0 <= idx.t.lo and idx.t.hi < n:
            return code
        if idx.atom:
            return f"({code} if 0 <= {code} < {n} else _ixerr({code}, {n}, {pos_of(node)}))"
        tv = self.temp()
        return f"({tv} if 0 <= ({tv} := {code}) < {n} else _ixerr({tv}, {n}, {pos_of(node)}))"

    def x_index(self, e, scope):
        base = self.expr(e.args[0], scope)
        if base.t.kind != "array":
            err(e, f"indexing a {base.t.describe()} value")
        key = self.index_key(self.expr(e.args[1], scope), base.t.size, e)
        et = base.t.elem.with_const() if base.t.const else base.t.elem
        return R(f"{base.code}[{key}]", et)

    def x_member(self, e, scope):
        base = self.expr(e.args[0], scope)
        if base.t.kind != "struct":
            err(e, f"field '{e.value}' of a {base.t.describe()} value")
        i = base.t.field_index(e.value)
        if i < 0:
            err(e, f"no field '{e.value}' in {base.t.describe()}")
        ft = base.t.fields[i][1]
        return R(f"{base.code}[{i}]", ft.with_const() if base.t.const else ft)

    def fold(self, r: R, *operands: R) -> R:
        """``r`` as a literal when all operands are known (left as is when evaluation fails)."""
        if not r.t.scalar or any(o.value is None for o in operands):
            return r
        try:
            v = eval(r.code, self.folding_namespace())
        except EvaluationError:
            return r
        if r.t.numeric_kind == "i" and not isinstance(v, bool):
            if not INT32_MIN <= v <= INT32_MAX:
                return r
            return R(literal(v, INT32), VT("int", v, v), atom=True, value=v)
        t = BOOL if isinstance(v, bool) else DOUBLE
        return R(literal(v, t), t, atom=True, value=v)

    def folding_namespace(self) -> dict:  # pragma: no cover - provided by the module compiler
        raise NotImplementedError

    def x_unary(self, e, scope):
        a = self.expr(e.args[0], scope)
        return self.fold(self.unop(e, a), a)

    def unop(self, e, a: R) -> R:
        op = e.op
        if op == "!":
            return R(f"(not {self.truth(a, e)})", BOOL)
        if not a.t.numeric_kind:
            err(e, f"operator '{op}' on a {a.t.describe()} value")
        if op == "+":
            return a
        if op == "-":
            if checked_kind(e) == "d":
                return R(f"(-{a.code})", DOUBLE)
            if not a.unchecked and -a.t.lo <= INT32_MAX:
                return R(f"(-{a.code})", VT("int", -a.t.hi, -a.t.lo))
            return R(f"(-{a.code})", INT32, unchecked=True)
        if op == "~":
            if a.t.numeric_kind != "i":
                err(e, "operator '~' needs an integer")
            return R(f"(~{self.need(a, pos_of(e))})", INT32)
        err(e, f"unknown operator '{op}'")

    def x_binary(self, e, scope):
        return self.binop(e.op, self.expr(e.args[0], scope), self.expr(e.args[1], scope), e)

    def binop(self, op: str, a: R, b: R, e) -> R:
        """``a op b`` of two compiled operands, folded when both are known.  ``e``: the node whose type (as
        the checker wrote it) is the result's -- the operation itself, or the compound assignment or the
        ``++``/``--`` it is part of; it also locates errors."""
        return self.fold(self.binop_code(op, a, b, e), a, b)

    def binop_code(self, op: str, a: R, b: R, e) -> R:
        p = pos_of(e)
        if op in ("&&", "||", "imply"):
            ca, cb = self.truth(a, e), self.truth(b, e)
            if op == "imply":
                return R(f"(not {ca} or {cb})", BOOL)
            code = f"({ca} {'and' if op == '&&' else 'or'} {cb})"
            if a.t.kind != "bool" or b.t.kind != "bool":
                code = f"(True if {code} else False)"
            return R(code, BOOL)
        ka, kb = a.t.numeric_kind, b.t.numeric_kind
        if not ka or not kb:
            if op in ("==", "!=") and a.t.compatible(b.t) and b.t.compatible(a.t):
                return R(f"({a.code} {op} {b.code})", BOOL)
            err(e, f"operator '{op}' on {a.t.describe()} and {b.t.describe()}")
        both_int = checked_kind(e) == "i"  # int or double arithmetic: the checker's type of the result
        if op in _CMP:
            return R(f"({self.need(a, p)} {op} {self.need(b, p)})", BOOL)
        if op in ("+", "-", "*"):
            if both_int:
                code = f"({a.code} {op} {b.code})"
                if not a.unchecked and not b.unchecked:  # interval of the exact result
                    (l1, h1), (l2, h2) = (a.t.lo, a.t.hi), (b.t.lo, b.t.hi)
                    if op == "+":
                        lo, hi = l1 + l2, h1 + h2
                    elif op == "-":
                        lo, hi = l1 - h2, h1 - l2
                    else:
                        c = (l1 * l2, l1 * h2, h1 * l2, h1 * h2)
                        lo, hi = min(c), max(c)
                    if INT32_MIN <= lo and hi <= INT32_MAX:
                        return R(code, VT("int", lo, hi))
                return R(code, INT32, unchecked=True)
            return R(f"({self.need(a, p)} {op} {self.need(b, p)})", DOUBLE)
        if op == "/":
            if both_int and b.value is not None and int(b.value) > 0 and not a.unchecked and a.t.lo >= 0:
                d = int(b.value)
                return R(f"({a.code} // {d})", VT("int", a.t.lo // d, a.t.hi // d))
            if both_int:
                return R(f"_idiv({self.need(a, p)}, {self.need(b, p)}, {p})", INT32)
            if b.value is not None and float(b.value) != 0.0:
                return R(f"({self.need(a, p)} / {self.need(b, p)})", DOUBLE)
            return R(f"_fdiv({self.need(a, p)}, {self.need(b, p)})", DOUBLE)
        if not both_int:
            err(e, f"operator '{op}' needs integer operands")
        positive = b.value is not None and int(b.value) > 0 and not a.unchecked and a.t.lo >= 0
        if op == "%":
            if positive:  # C and Python agree for a non-negative dividend
                return R(f"({a.code} % {int(b.value)})", VT("int", 0, min(a.t.hi, int(b.value) - 1)))
            return R(f"_imod({self.need(a, p)}, {self.need(b, p)}, {p})", INT32)
        if op == "<<":
            return R(f"_shl({self.need(a, p)}, {self.need(b, p)}, {p})", INT32)
        if op == ">>":
            return R(f"_shr({self.need(a, p)}, {self.need(b, p)}, {p})", INT32)
        if op in ("&", "|", "^"):
            t = BOOL if e.type.kind == "bool" else INT32
            return R(f"({self.need(a, p)} {op} {self.need(b, p)})", t)
        err(e, f"unknown operator '{op}'")

    def x_ternary(self, e, scope):
        c = self.expr(e.args[0], scope)
        a = self.expr(e.args[1], scope)
        b = self.expr(e.args[2], scope)
        cc = self.truth(c, e.args[0])
        p = pos_of(e)
        ka, kb = a.t.numeric_kind, b.t.numeric_kind
        if ka and kb:
            if checked_kind(e) == "i":
                if e.type.kind == "bool":
                    t = BOOL
                elif a.unchecked or b.unchecked:
                    t = INT32
                else:
                    t = VT("int", min(a.t.lo, b.t.lo), max(a.t.hi, b.t.hi))
                return R(f"({self.need(a, p)} if {cc} else {self.need(b, p)})", t)
            ca = a.code if ka == "d" else f"float({self.need(a, p)})"
            cb = b.code if kb == "d" else f"float({self.need(b, p)})"
            return R(f"({ca} if {cc} else {cb})", DOUBLE)
        if not a.t.shape_equal(b.t):
            err(e, f"conditional branches of types {a.t.describe()} and {b.t.describe()}")
        return R(f"({a.code} if {cc} else {b.code})", a.t.with_const() if (a.t.const or b.t.const) else a.t)

    def x_comma(self, e, scope):
        parts = [self.expr(x, scope) for x in e.args]
        last = parts[-1]
        return R(f"({', '.join(p.code for p in parts)})[-1]", last.t, last.unchecked)

    def x_quant(self, e, scope):
        name, ts, line, col = e.value
        t = declared(ts)
        if t.kind != "int":
            err(e, f"'{e.op}' needs a bounded integer range")
        inner = Scope(scope)
        py = self.temp("_q")
        inner.names[name] = Sym("local", py, t.with_const())
        body = self.expr(e.args[0], inner)
        rng = f"range({t.lo}, {t.hi + 1})"
        if e.op == "sum":
            if checked_kind(e) != "i":
                err(e, "'sum' needs an integer body")
            return R(f"sum({self.need(body, pos_of(e))} for {py} in {rng})", INT32, unchecked=True)
        fn = "all" if e.op == "forall" else "any"
        return R(f"{fn}({self.truth(body, e)} for {py} in {rng})", BOOL)

    # ---------------------------------------------------------------------- calls
    def x_call(self, e, scope):
        name = e.value
        s = scope.lookup(name)
        if s is not None and s.kind == "func":
            return self.user_call(e, s, scope)
        if name in RANDOM:
            err(e, f"the random function '{name}' cannot be evaluated deterministically")
        if name in ("min", "max") and s is None:
            return self.minmax(e, scope)
        if name not in BUILTINS or s is not None:
            err(e, f"unknown function '{name}'")
        _, kinds, _, takes_pos = BUILTINS[name]
        if len(e.args) != len(kinds):
            err(e, f"'{name}' takes {len(kinds)} argument(s), got {len(e.args)}")
        p = pos_of(e)
        if name == "pow" and len(e.args) == 2:
            square = self.int_square(e, scope, p)
            if square is not None:
                return square
        codes = []
        for a_node, kind in zip(e.args, kinds):
            a = self.expr(a_node, scope)
            if not a.t.numeric_kind or (kind == "i" and a.t.numeric_kind != "i"):
                err(a_node, f"argument of '{name}' must be {'an integer' if kind == 'i' else 'a number'}")
            codes.append(self.need(a, p))
        if takes_pos:
            codes.append(p)
        t = {"double": DOUBLE, "int": INT32, "bool": BOOL}[e.type.kind]  # the checker's return type
        if name == "sqrt":  # the library's sqrt where it is defined (also -0.0 and inf), inline
            x = self.temp()
            return R(f"(_msqrt({x}) if ({x} := {codes[0]}) >= 0.0 else b_sqrt({x}))", t)
        return R(f"b_{name}({', '.join(codes)})", t)

    def int_square(self, e, scope, p: str) -> Optional[R]:
        """``pow(n, 2)`` of an int ``n`` with ``|n| <= 2^26``: ``n * n`` is a double exactly, so it is what
        ``pow`` returns (its error is below one unit in the last place); larger ``n`` call ``pow``."""
        ex = e.args[1]
        if ex.kind not in ("int", "double") or ex.value != 2:
            return None
        a = self.expr(e.args[0], scope)
        if a.t.numeric_kind != "i":
            return None
        x = self.temp()
        full = self.need(R(x, a.t, a.unchecked), p)
        code = f"(float({x} * {x}) if -67108864 <= ({x} := {a.code}) <= 67108864 else b_pow({full}, 2.0))"
        return R(code, DOUBLE)

    def minmax(self, e, scope):
        """``min``/``max`` of two numbers (an extension: not among UPPAAL's documented built-ins)."""
        if len(e.args) != 2:
            err(e, f"'{e.value}' takes 2 arguments")
        a, b = (self.expr(x, scope) for x in e.args)
        if not a.t.numeric_kind or not b.t.numeric_kind:
            err(e, f"arguments of '{e.value}' must be numbers")
        p = pos_of(e)
        t = INT32 if checked_kind(e) == "i" else DOUBLE
        ca, cb = self.need(a, p), self.need(b, p)
        if t is DOUBLE:
            fn = "b_fmin" if e.value == "min" else "b_fmax"
            return R(f"{fn}({ca}, {cb})", DOUBLE)
        return R(f"{e.value}({ca}, {cb})", INT32)

    def user_call(self, e, s: Sym, scope) -> R:
        if self.const_only:
            err(e, f"call of '{e.value}' in a constant expression")
        if len(e.args) != len(s.params):
            err(e, f"'{e.value}' takes {len(s.params)} argument(s), got {len(e.args)}")
        if s.inline is not None and not any(effects(a, scope) for a in e.args):
            return self.inline_call(e, s, scope)
        codes = []
        for a_node, (pname, pt, ref) in zip(e.args, s.params):
            if not ref:
                a = self.expr(a_node, scope)
                if pname in s.nocopy and not pt.scalar and pt.unconst().shape_equal(a.t):
                    codes.append(a.code)  # the callee only reads it: no copy needed
                else:
                    codes.append(self.conv(a, pt.unconst(), a_node))
                continue
            if pt.scalar and pt.const:  # a constant reference reads a private copy
                codes += [f"[{self.conv(self.expr(a_node, scope), pt.unconst(), a_node)}]", "0"]
            elif pt.scalar:
                lv = self.lvalue(a_node, scope)
                if not (pt.shape_equal(lv.t) or (pt.const and pt.compatible(lv.t))):
                    err(a_node, f"reference parameter '{pname}' of type {pt.describe()} given {lv.t.describe()}")
                codes.extend(lv.ref_pair())
            else:
                a = self.expr(a_node, scope)
                if not pt.compatible(a.t) or a.t.kind != pt.kind:
                    err(a_node, f"reference parameter '{pname}' of type {pt.describe()} given {a.t.describe()}")
                if a.t.const and not pt.const:
                    err(a_node, f"constant passed to the non-constant reference parameter '{pname}'")
                if not a.atom and not (a.code.endswith("]")):
                    err(a_node, f"reference parameter '{pname}' needs a variable")
                codes.append(a.code)
        return R(f"{s.py}({', '.join(codes)})", returned(s.t))

    def inline_call(self, e, s: Sym, scope) -> R:
        """The callee's return expression with the (converted) arguments substituted."""
        body, decl_scope = s.inline
        inner = Scope(decl_scope)
        for a_node, (pname, pt, _) in zip(e.args, s.params):
            a = self.expr(a_node, scope)
            code = self.conv(a, pt.unconst(), a_node)
            atom = code == a.code and a.atom
            inner.names[pname] = Sym("inline", self.temp("_a"), pt.unconst(),
                                     {"code": code, "atom": atom, "used": False,
                                      "const": a.value if atom else None})
        r = self.expr(body, inner)
        t = returned(s.t)
        code = self.conv(r, t, body)
        return R(code, t, atom=r.atom and code == r.code, value=r.value if code == r.code else None)

    # ------------------------------------------------------------------ lvalues
    def lvalue(self, e: Expr, scope: Scope, allow_const: bool = False) -> "LV":
        if e.kind == "id":
            s = scope.lookup(e.value)
            if s is None:
                err(e, f"unknown identifier '{e.value}'")
            if s.kind in ("func", "chan"):
                err(e, f"'{e.value}' is not a variable")
            if (s.kind == "const" or s.t.const) and not allow_const:
                err(e, f"cannot assign to the constant '{e.value}'")
            if self.const_only:
                err(e, f"assignment in a constant expression")
            if s.kind == "const":
                if s.t.scalar:
                    err(e, f"constant '{e.value}' cannot be passed by reference")
                return LV("name", s.t, name=s.py)
            if s.kind == "gvar":
                if not allow_const:
                    self.globals_written.add(s.py)
                return LV("name", s.t, name=s.py, is_global=True)
            if s.kind == "local":
                return LV("name", s.t, name=s.py)
            if s.kind == "boxed":
                return LV("item", s.t, container=s.py, key="0")
            if s.kind == "sref":
                return LV("item", s.t, container=f"{s.py}_c", key=f"{s.py}_k")
        if e.kind in ("index", "member"):
            base = self.expr(e.args[0], scope)
            if base.t.const and not allow_const:
                err(e, "cannot assign to a part of a constant")
            if e.kind == "index":
                if base.t.kind != "array":
                    err(e, f"indexing a {base.t.describe()} value")
                key = self.index_key(self.expr(e.args[1], scope), base.t.size, e)
                t = base.t.elem
            else:
                if base.t.kind != "struct":
                    err(e, f"field '{e.value}' of a {base.t.describe()} value")
                i = base.t.field_index(e.value)
                if i < 0:
                    err(e, f"no field '{e.value}' in {base.t.describe()}")
                key, t = str(i), base.t.fields[i][1]
            return LV("item", t.with_const() if base.t.const else t, container=base.code, key=key,
                      simple=base.atom and (key.isdigit() or key.isidentifier()))
        err(e, "expression is not assignable")


@dataclass
class LV:
    """An assignable location: a Python name, or ``container[key]``."""

    kind: str
    t: VT
    name: str = ""
    container: str = ""
    key: str = ""
    is_global: bool = False
    simple: bool = True

    def ref_pair(self) -> list[str]:
        if self.kind == "name":
            if not self.is_global:
                raise EvaluationError("internal error: an unboxed local passed by reference")
            return ["_G", repr(self.name)]
        return [self.container, self.key]


__all__ = ["ExprCompiler", "LV", "R", "Scope", "Sym", "err", "literal", "pos_of"]
