"""Native (numba) kernels of the model's stateless functions, with the generated Python as reference.

A function qualifies when it reads and writes no variable of the state (only its parameters, locals
and constants; see :func:`commonupproad.uppaal.verify.memo.stateless`), calls only qualifying
functions, and every aggregate it touches (parameters, locals, constants) has only ``int`` and
``bool`` leaves.  Its body is compiled a second time, by :class:`NativeFunctionCompiler`, into
Python source that numba compiles in nopython mode: every aggregate is one flat ``int64`` array
(fields and elements in declaration order, bools as 0/1), a part of it is a slice (a view, so
references alias as in C), value parameters and assignments copy.

The kernel is never trusted to be more than a faster route to the reference's answer:

* every int operation whose result may leave 32 bits is checked at once (64-bit arithmetic then
  never wraps); every range, index, division and domain check of the reference is made too;
* any failed check, or anything else the kernel raises, runs the generated Python function on the
  same arguments instead, so the result, the written references and the error message are the
  reference's (a stateless function's outcome depends on its arguments only).

Where the kernel runs, its results equal the reference's: the differential tests compare them on
random arguments.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional

from ...errors import Error
from ..lang.ast import Expr
from .compiler import FunctionCompiler, ModuleCompiler
from .expressions import LV, R, Scope, Sym, err
from .runtime import BUILTINS, INT32_MAX, INT32_MIN, EvaluationError
from .values import BOOL, DOUBLE, INT32, VT, default_value


class NativeUnsupported(Error):
    """The function uses something the kernel compiler does not treat (it keeps its Python code)."""


# ----------------------------------------------------------------------------- layout
def flat_size(t: VT) -> int:
    """Leaves of an aggregate of int/bool leaves (NativeUnsupported for any other leaf)."""
    if t.kind == "array":
        return t.size * flat_size(t.elem)
    if t.kind == "struct":
        return sum(flat_size(ft) for _, ft in t.fields)
    if t.kind in ("int", "bool"):
        return 1
    raise NativeUnsupported(f"an aggregate with a {t.kind} leaf")


def field_offset(t: VT, i: int) -> int:
    return sum(flat_size(ft) for _, ft in t.fields[:i])


def flatten_value(t: VT, v, out: list) -> None:
    if t.kind == "array":
        for x in v:
            flatten_value(t.elem, x, out)
    elif t.kind == "struct":
        for (_, ft), x in zip(t.fields, v):
            flatten_value(ft, x, out)
    else:
        out.append(int(v))


def unflatten_value(t: VT, flat, k: int = 0):
    """(nested value, next position) of the stored representation (lists; bools as bools)."""
    if t.kind == "array":
        out = []
        for _ in range(t.size):
            x, k = unflatten_value(t.elem, flat, k)
            out.append(x)
        return out, k
    if t.kind == "struct":
        out = []
        for _, ft in t.fields:
            x, k = unflatten_value(ft, flat, k)
            out.append(x)
        return out, k
    v = flat[k]
    return (bool(v) if t.kind == "bool" else int(v)), k + 1


def _aggregate_paths(t: VT, code: str, out: list) -> None:
    """The code of every list of a value of type ``t`` (itself, then its aggregate parts)."""
    if t.kind in ("array", "struct"):
        out.append(code)
        types = [t.elem] * t.size if t.kind == "array" else [ft for _, ft in t.fields]
        for i, ft in enumerate(types):
            _aggregate_paths(ft, f"{code}[{i}]", out)


def _leaf_paths(t: VT, code: str, out: list) -> None:
    if t.kind == "array":
        for i in range(t.size):
            _leaf_paths(t.elem, f"{code}[{i}]", out)
    elif t.kind == "struct":
        for i, (_, ft) in enumerate(t.fields):
            _leaf_paths(ft, f"{code}[{i}]", out)
    else:
        out.append((code, t.kind))


def _rebuild_code(t: VT, flat: str, pos: list) -> str:
    if t.kind == "array":
        return "[" + ", ".join(_rebuild_code(t.elem, flat, pos) for _ in range(t.size)) + "]"
    if t.kind == "struct":
        return "[" + ", ".join(_rebuild_code(ft, flat, pos) for _, ft in t.fields) + "]"
    k = pos[0]
    pos[0] += 1
    return f"bool({flat}[{k}])" if t.kind == "bool" else f"{flat}[{k}]"


_SMALL = 64  # aggregates up to this many leaves are converted by generated code, larger ones by loops


# ----------------------------------------------------------------------------- helpers
def _helpers_source() -> str:
    """The kernels' run-time helpers: the reference's checks, failing with a plain exception."""
    return f'''
def _fail():
    raise ValueError("native check failed")

def _i32(v, pos):
    if v < {INT32_MIN} or v > {INT32_MAX}:
        _fail()
    return v

def _rng(v, lo, hi):
    if v < lo or v > hi:
        _fail()
    return v

def _ix(v, n):
    if v < 0 or v >= n:
        _fail()
    return v

def _tobool(v, pos):
    if v != 0 and v != 1:
        _fail()
    return v == 1

def _idiv(a, b, pos):
    if b == 0:
        _fail()
    q = abs(a) // abs(b)
    if (a < 0) != (b < 0):
        q = -q
    if q > {INT32_MAX}:
        _fail()
    return q

def _imod(a, b, pos):
    if b == 0:
        _fail()
    r = abs(a) % abs(b)
    return -r if a < 0 else r

def _shl(a, b, pos):
    if b < 0 or b >= 32:
        _fail()
    return _i32(a << b, pos)

def _shr(a, b, pos):
    if b < 0 or b >= 32:
        _fail()
    return a >> b

def _fdiv(a, b):
    if b == 0.0:
        _fail()
    return a / b

def _sq(v):
    if v < -67108864 or v > 67108864:
        _fail()
    return float(v * v)

def _nsqrt(x):
    if not x >= 0.0:
        _fail()
    return math.sqrt(x)

def _fin(x):
    if not math.isfinite(x):
        _fail()
    return x

def b_pow(x, y):
    if x == 0.0 or not math.isfinite(x) or not math.isfinite(y):
        _fail()
    if x < 0.0 and y != math.floor(y):
        _fail()
    return _fin(x ** y)

def b_fabs(x):
    return abs(x)

def b_cos(x):
    return _fin(math.cos(_fin(x)))

def b_sin(x):
    return _fin(math.sin(_fin(x)))

def b_tan(x):
    return _fin(math.tan(_fin(x)))

def b_atan(x):
    return math.atan(_fin(x))

def b_atan2(y, x):
    return math.atan2(_fin(y), _fin(x))

def b_exp(x):
    return _fin(math.exp(_fin(x)))

def b_floor(x):
    return float(math.floor(_fin(x)))

def b_ceil(x):
    return float(math.ceil(_fin(x)))

def b_hypot(x, y):
    return _fin(math.hypot(_fin(x), _fin(y)))

def b_fint(x, pos):
    _fin(x)
    v = int(x)
    if v < {INT32_MIN} or v > {INT32_MAX} or x >= 2147483648.0 or x <= -2147483649.0:
        _fail()
    return v

def b_round(x):
    _fin(x)
    a = abs(x)
    r = math.floor(a)
    if a - r >= 0.5:
        r += 1.0
    return math.copysign(r, x)

def b_fmin(x, y):
    if x != x:
        return y
    if y != y:
        return x
    return y if y < x else x

def b_fmax(x, y):
    if x != x:
        return y
    if y != y:
        return x
    return y if y > x else x

def b_abs(a, pos):
    return _i32(abs(a), pos)

def _set(c, k, v):
    c[k] = v
    return v

def _aset(t, v):
    t[:] = v
    return t

def _aeq(a, b):
    for i in range(a.shape[0]):
        if a[i] != b[i]:
            return False
    return True
'''


_NATIVE_BUILTINS = frozenset(["pow", "fabs", "cos", "sin", "tan", "atan", "atan2", "exp", "floor", "ceil",
                              "hypot", "fint", "abs", "round", "fmin", "fmax"])


@dataclass
class AR(R):
    """An aggregate operand: ``arr[off : off + size]`` of a flat array named ``arr``."""

    arr: str = ""
    off: object = 0  # int, or Python source of the offset


def _add(off, extra):
    if isinstance(off, int) and isinstance(extra, int):
        return off + extra
    if extra == 0:
        return off
    if off == 0:
        return extra
    return f"({off} + {extra})"


def _aggr(arr: str, off, t: VT, whole: bool = False, atom: bool = True) -> AR:
    n = flat_size(t)
    code = arr if whole else f"{arr}[{off}:{_add(off, n)}]"
    return AR(code, t, atom=atom, arr=arr, off=off)


class KernelModule:
    """Constants and functions of the kernels (one namespace, compiled by numba)."""

    def __init__(self, module: ModuleCompiler):
        self.module = module
        self.sources: dict[str, str] = {}  # python name -> kernel source
        self.constants: dict[str, list] = {}  # kernel name -> flat values
        self.counter = 0

    def constant(self, py: str, t: VT) -> str:
        name = f"_K_{py}"
        if name not in self.constants:
            flat: list = []
            flatten_value(t, self.module.ns[py], flat)
            self.constants[name] = flat
        return name

    def default(self, t: VT) -> str:
        self.counter += 1
        name = f"_KD{self.counter}"
        flat: list = []
        flatten_value(t, default_value(t), flat)
        self.constants[name] = flat
        return name


class NativeFunctionCompiler(FunctionCompiler):
    """The kernel source of one stateless function (see the module docstring)."""

    def __init__(self, module: ModuleCompiler, func: Sym, kernels: KernelModule, native: set,
                 state: Optional[dict] = None):
        super().__init__(module, func)
        self.kernels = kernels
        self.native = native  # python names of functions that have kernels (callees must)
        #: None: a stateless function; else the state variables (aggregates of int and bool leaves) the
        #: function names, python name -> type, in order: each becomes an array parameter ``_G_<name>``
        self.state = state
        self.written: set = set()  # the state variables it may write (assigned, or passed by reference)

    def _mark_written(self, e: Expr, scope: Scope) -> None:
        while e.kind in ("index", "member"):
            e = e.args[0]
        if e.kind == "id" and self.state is not None:
            s = scope.lookup(e.value)
            if s is not None and s.kind == "gvar":
                self.written.add(s.py)

    def _state(self, s: Sym) -> Optional[str]:
        """The array parameter of the state variable ``s`` (None when ``s`` is none or not allowed)."""
        if self.state is None or s.kind != "gvar" or s.t.const or s.t.scalar:
            return None
        flat_size(s.t)  # int and bool leaves only
        self.state.setdefault(s.py, s.t)
        return f"_G_{s.py}"

    def folding_namespace(self) -> dict:
        return self.module.ns

    def type_ref(self, t: VT) -> str:
        raise NativeUnsupported("a checked conversion between aggregate types")

    # ------------------------------------------------------------------ names
    def x_id(self, e, scope):
        s = scope.lookup(e.value)
        arr = self._state(s) if s is not None else None
        if arr is not None:
            return _aggr(arr, 0, s.t, whole=True)
        if s is not None and not s.t.scalar and s.kind in ("const", "gvar", "local"):
            if s.kind == "local":
                return _aggr(s.py, 0, s.t, whole=True)
            if not s.t.const:
                raise NativeUnsupported(f"state variable '{e.value}'")
            return _aggr(self.kernels.constant(s.py, s.t), 0, s.t, whole=True)
        if s is not None and s.kind == "gvar":
            raise NativeUnsupported(f"state variable '{e.value}'")
        return super().x_id(e, scope)

    def _part(self, e, scope):
        """(base AR, offset of the part, type of the part) of an index / member expression."""
        base = self.expr(e.args[0], scope)
        if not isinstance(base, AR):
            raise NativeUnsupported("a part of a computed aggregate")
        if e.kind == "index":
            if base.t.kind != "array":
                err(e, f"indexing a {base.t.describe()} value")
            key = self.index_key(self.expr(e.args[1], scope), base.t.size, e)
            et = base.t.elem
            stride = flat_size(et)
            step = int(key) * stride if key.lstrip("-").isdigit() else (key if stride == 1 else f"({key} * {stride})")
        else:
            if base.t.kind != "struct":
                err(e, f"field '{e.value}' of a {base.t.describe()} value")
            i = base.t.field_index(e.value)
            if i < 0:
                err(e, f"no field '{e.value}' in {base.t.describe()}")
            et = base.t.fields[i][1]
            step = field_offset(base.t, i)
        et = et.with_const() if base.t.const else et
        return base, _add(base.off, step), et

    def x_index(self, e, scope):
        return self._access(e, scope)

    def x_member(self, e, scope):
        return self._access(e, scope)

    def _access(self, e, scope):
        base, off, t = self._part(e, scope)
        if t.scalar:
            if t.kind == "bool":
                return R(f"({base.arr}[{off}] != 0)", t)
            return R(f"{base.arr}[{off}]", t)
        return _aggr(base.arr, off, t, atom=base.atom)

    def lvalue(self, e: Expr, scope: Scope, allow_const: bool = False) -> LV:
        self._mark_written(e, scope)
        if e.kind == "id":
            s = scope.lookup(e.value)
            arr = self._state(s) if s is not None else None
            if arr is not None:
                return LV("name", s.t, name=arr)
            if s is not None and s.kind == "gvar":
                raise NativeUnsupported(f"state variable '{e.value}'")
            lv = super().lvalue(e, scope, allow_const)
            if not lv.t.scalar and s is not None and s.kind == "const":
                lv = LV("name", lv.t, name=self.kernels.constant(s.py, s.t))
            return lv
        if e.kind in ("index", "member"):
            base, off, t = self._part(e, scope)
            if base.t.const and not allow_const:
                err(e, "cannot assign to a part of a constant")
            if t.scalar:
                key = str(off)
                return LV("item", t, container=base.arr, key=key, simple=key.isdigit() or key.isidentifier())
            return LV("name", t, name=f"{base.arr}[{off}:{_add(off, flat_size(t))}]")
        err(e, "expression is not assignable")

    # --------------------------------------------------------------- conversions
    def conv(self, r: R, t: VT, node) -> str:
        if t.kind in ("int", "bool") and t.kind == "int" and r.t.numeric_kind == "i" and r.value is None:
            lo, hi = t.lo, t.hi
            if r.t.kind == "bool" and lo <= 0 and 1 <= hi:
                return f"(1 if {r.code} else 0)"
            if r.t.kind == "int" and not r.unchecked and lo <= r.t.lo and r.t.hi <= hi:
                return r.code
            return f"_rng({self.need(r, '0:0')}, {lo}, {hi})"
        if t.scalar:
            code = super().conv(r, t, node)
            if "_rerr(" in code:
                raise NativeUnsupported("a constant out of range")
            return code
        if t.kind in ("void", "chan") or not t.compatible(r.t):
            return super().conv(r, t, node)
        if not t.shape_equal(r.t):
            raise NativeUnsupported("a checked conversion between aggregate types")
        flat_size(t)
        return f"({r.code}).copy()"

    def index_key(self, idx: R, n: int, node) -> str:
        if idx.t.numeric_kind != "i":
            err(node, "array index must be an integer")
        if idx.value is not None:
            v = int(idx.value)
            if 0 <= v < n:
                return str(v)
            raise NativeUnsupported("a constant index out of bounds")
        code = self.need(idx, "'0:0'")
        if idx.t.kind == "int" and not idx.unchecked and 0 <= idx.t.lo and idx.t.hi < n:
            return code
        return f"_ix({code}, {n})"

    def int_square(self, e, scope, p: str) -> Optional[R]:
        ex = e.args[1]
        if ex.kind not in ("int", "double") or ex.value != 2:
            return None
        a = self.expr(e.args[0], scope)
        if a.t.numeric_kind != "i":
            return None
        return R(f"_sq({self.need(a, p)})", DOUBLE)

    def binop_code(self, op: str, a: R, b: R, e) -> R:
        if op in ("==", "!=") and not a.t.scalar:
            if not (isinstance(a, AR) and isinstance(b, AR)) or not a.t.compatible(b.t) \
                    or not b.t.compatible(a.t):
                raise NativeUnsupported("a comparison of aggregates")
            code = f"_aeq({a.code}, {b.code})"
            return R(code if op == "==" else f"(not {code})", BOOL)
        r = super().binop_code(op, a, b, e)
        if r.unchecked:
            return R(f"_i32({r.code}, '0:0')", INT32)
        return r

    def unop(self, e, a: R) -> R:
        r = super().unop(e, a)
        if r.unchecked:
            return R(f"_i32({r.code}, '0:0')", INT32)
        return r

    def x_ternary(self, e, scope):
        r = super().x_ternary(e, scope)
        if not r.t.scalar:
            raise NativeUnsupported("a conditional aggregate")
        return r

    def x_comma(self, e, scope):
        raise NativeUnsupported("the comma operator")

    def x_quant(self, e, scope):
        raise NativeUnsupported(f"'{e.op}' expressions")

    def x_call(self, e, scope):
        name = e.value
        s = scope.lookup(name)
        if s is not None and s.kind == "func":
            if s.inline is None and s.py not in self.native:
                raise NativeUnsupported(f"a call of '{name}' (no kernel)")
            return self.user_call(e, s, scope)
        if name == "sqrt" and s is None:
            a = self.expr(e.args[0], scope) if len(e.args) == 1 else None
            if a is None or not a.t.numeric_kind:
                return super().x_call(e, scope)
            return R(f"_nsqrt({self.need(a, '0:0')})", DOUBLE)
        if name in BUILTINS and s is None and name not in _NATIVE_BUILTINS:
            raise NativeUnsupported(f"the built-in '{name}'")
        if name in ("min", "max") and s is None:
            r = super().x_call(e, scope)
            if r.t.kind == "double":
                raise NativeUnsupported(f"'{name}' of doubles")
            return r
        return super().x_call(e, scope)

    def user_call(self, e, s: Sym, scope) -> R:
        for a, (_, pt, ref) in zip(e.args, s.params):
            if ref and not pt.const:
                self._mark_written(a, scope)
        for _, pt, ref in s.params:
            if not pt.scalar:
                flat_size(pt)
        if not s.t.scalar and s.t.kind != "void":
            flat_size(s.t)
        return super().user_call(e, s, scope)

    # ------------------------------------------------------------------ declarations
    def type_default(self, t: VT) -> str:
        return self.kernels.default(t)

    def init_code(self, e: Expr, t: VT, scope: Scope) -> str:
        """A local aggregate's ``{...}`` initialiser of constant leaves: a fresh copy of a flat constant."""
        if e.kind != "initlist":
            return super().init_code(e, t, scope)
        flat: list = []
        self._const_leaves(e, t, scope, flat)
        self.kernels.counter += 1
        name = f"_KI{self.kernels.counter}"
        self.kernels.constants[name] = flat
        return f"{name}.copy()"

    def _const_leaves(self, e: Expr, t: VT, scope: Scope, out: list) -> None:
        if t.kind in ("array", "struct"):
            types = [t.elem] * t.size if t.kind == "array" else [ft for _, ft in t.fields]
            if e.kind != "initlist" or len(e.args) != len(types):
                raise NativeUnsupported("a list initialiser that is not a constant of the declared shape")
            for a, at in zip(e.args, types):
                self._const_leaves(a, at, scope, out)
            return
        if t.kind not in ("int", "bool") or e.kind == "initlist":
            raise NativeUnsupported(f"a list initialiser with a {t.kind} leaf")
        try:
            v = self.const_int(e, scope, "initialiser")
        except EvaluationError:
            raise NativeUnsupported("a list initialiser with a leaf that is not constant") from None
        if t.kind == "bool":
            v = 1 if v else 0
        elif not t.lo <= v <= t.hi:
            raise NativeUnsupported("a list initialiser with a leaf out of its range")
        out.append(v)

    def local_decls(self, decls, scope: Scope, ind: int) -> None:
        n0 = len(self.lines)
        super().local_decls(decls, scope, ind)
        for k in range(n0, len(self.lines)):  # aggregate defaults: fresh copies of the flat constant
            line = self.lines[k]
            if "(_KD" in line and ")[:]" in line:
                self.lines[k] = line.replace(")[:]", ").copy()")
            elif "_copy(_KD" in line:
                self.lines[k] = line.replace("_copy(", "(", 1).rstrip() + ".copy()"

    def function_source(self, d, scope) -> str:
        for pname, pt, ref in self.func.params:
            if not pt.scalar:
                flat_size(pt)
            elif ref and pt.kind not in ("int", "bool", "double"):
                raise NativeUnsupported("a reference to a clock")
        if not self.func.t.scalar and self.func.t.kind != "void":
            flat_size(self.func.t)
        src = super().function_source(d, scope)
        if self.globals_written:
            raise NativeUnsupported("a function writing a global")
        lines = src.split("\n")
        if self.state:  # the state variables it names: array parameters after its own
            head = lines[0]
            i = head.rindex(")")
            extra = ", ".join(f"_G_{py}" for py in self.state)
            lines[0] = head[:i] + (", " if head[head.index("(") + 1:i].strip() else "") + extra + head[i:]
        if self.func.t.kind != "void" and len(lines) >= 2 and lines[-2].strip().startswith("_noret("):
            lines[-2] = "    _fail()" if False else "    raise ValueError('function ended without a value')"
        return "\n".join(lines)


# ----------------------------------------------------------------------------- building
def _wrapper_source(py: str, params: list, ret: VT, state: tuple = ()) -> str:
    """A Python function with the reference's calling convention.  While ``_mode[0]`` is 0 it runs the
    reference and adds its CPU time to ``_spent[0]``; past ``_budget`` seconds it turns to the kernel
    (``_mode[0]`` = 1): converts the arguments, calls the kernel, writes the references back and
    converts the result; any failure runs the reference.  ``_mode[0]`` = 2: the kernel could not be
    compiled, the reference runs.

    ``state``: the state variables (python name, type, whether it may write them) the function names.
    Their values are read from the namespace ``_NS`` with the arguments, and those it may write are
    written back leaf by leaf (every list keeps its identity); a reference argument that is one of
    their parts runs the reference (the kernel's arrays would not alias)."""
    args, conv, back = [], [], []
    leaves, views, merged_back = [], [], []  # int and bool leaves of the small arguments: one int64 buffer
    for k, (_, pt, ref) in enumerate(params):
        a = f"a{k}"
        if ref and pt.scalar:
            args += [a, f"{a}i"]
            cast = {"double": "float", "bool": "bool"}.get(pt.kind, "int")
            if pt.kind == "double":
                conv.append(f"    _b{k} = _np.array([{a}[{a}i]], _f64)")
                back.append(f"    {a}[{a}i] = {cast}(_b{k}[0])")
            else:
                views.append(f"    _b{k} = _buf[{len(leaves)}:{len(leaves) + 1}]")
                merged_back.append(f"    {a}[{a}i] = {cast}(_l[{len(leaves)}])")
                leaves.append(f"{a}[{a}i]")
            continue
        args.append(a)
        if pt.scalar:
            conv.append(f"    _b{k} = {a}")
            continue
        n = flat_size(pt)
        if n <= _SMALL:
            paths: list = []
            _leaf_paths(pt, a, paths)
            views.append(f"    _b{k} = _buf[{len(leaves)}:{len(leaves) + n}]")
            if ref:
                merged_back.append(f"    {a}[:] = {_rebuild_code(pt, '_l', [len(leaves)])}")
            leaves += [p for p, _ in paths]
            continue
        conv.append(f"    _b{k} = _np.array(_flat(_T{k}, {a}), _i64)")
        if ref:
            back.append(f"    {a}[:] = _unflat(_T{k}, _b{k}.tolist(), 0)[0]")
    fetch, alias = [], []
    for g, (gpy, gt, written) in enumerate(state):
        fetch.append(f"    _g{g} = _NS[{gpy!r}]")
        parts: list = []
        _aggregate_paths(gt, f"_g{g}", parts)
        refs = [f"a{k}" for k, (_, pt, ref) in enumerate(params) if ref]
        alias += [f"{a} is {x}" for a in refs for x in parts]
        paths = []
        _leaf_paths(gt, f"_g{g}", paths)
        views.append(f"    _G{g} = _buf[{len(leaves)}:{len(leaves) + len(paths)}]")
        if written:
            merged_back += [f"    {x} = {'bool' if kind == 'bool' else 'int'}(_l[{len(leaves) + i}])"
                            for i, (x, kind) in enumerate(paths)]
        leaves += [x for x, _ in paths]
    if leaves:  # one conversion for every small argument; each is a contiguous view of it
        conv = [f"    _buf = _np.array(({''.join(x + ', ' for x in leaves)}), _i64)"] + views + conv
    if alias:
        conv = [f"    if {' or '.join(alias)}:", f"        return _ref({', '.join(args)})"] + conv
    conv = fetch + conv
    if merged_back:
        back = ["    _l = _buf.tolist()"] + merged_back + back
    sig = ", ".join(args)
    call = ", ".join([f"_b{k}" if not (ref and pt.scalar) else f"_b{k}, 0" for k, (_, pt, ref) in enumerate(params)]
                     + [f"_G{g}" for g in range(len(state))])
    if ret.kind == "void":
        result = "None"
    elif ret.scalar:
        result = {"double": "float(_r)", "bool": "bool(_r)"}.get(ret.kind, "int(_r)")
    else:
        result = "_unflat(_TR, _r.tolist(), 0)[0]"
    return "\n".join([
        f"def _native({sig}):",
        "    if _mode[0] != 1:",
        "        if _mode[0] == 0:",
        "            _t = _clock()",
        f"            _r = _ref({sig})",
        "            _spent[0] += _clock() - _t",
        "            if _spent[0] > _budget[0]:",
        "                _mode[0] = 1",
        "            return _r",
        f"        return _ref({sig})",
        *conv,
        "    try:",
        f"        _r = _kernel({call})",
        "    except _CompileError:",
        "        _mode[0] = 2",
        f"        return _ref({sig})",
        "    except Exception:",
        f"        return _ref({sig})",
        *back,
        f"    return {result}",
    ]) + "\n"


@dataclass
class NativeFunctions:
    """What :func:`compile_native` built: the python names given kernels and why others were left."""

    compiled: list
    refused: dict  # python name -> reason
    kernels: dict  # python name -> numba dispatcher
    wrappers: dict  # python name -> Python wrapper (same calling convention as the reference)
    path: Optional[str] = None  # the kernel module's file (None: compiled in memory, not cached)
    cached: list = field(default_factory=list)  # entries whose machine code was on disk (loaded at once)


#: CPU seconds a function's reference code may take before its kernel is compiled (numba needs a few
#: seconds per model; a query answered sooner never pays for it).  Where this machine already holds
#: the kernels' machine code, it is loaded while the network is built and used from the first call.
COLD_BUDGET = 1.0


def cache_dir() -> Optional[str]:
    """Where kernel modules and their machine code are kept: ``$COMMONUPPROAD_KERNEL_CACHE``, else
    ``$XDG_CACHE_HOME/commonupproad/kernels`` (``~/.cache/...``).  None when it cannot be created or
    when the variable is set to the empty string (no disk cache)."""
    import os

    d = os.environ.get("COMMONUPPROAD_KERNEL_CACHE")
    if d is None:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        d = os.path.join(base, "commonupproad", "kernels")
    if not d:
        return None
    try:
        os.makedirs(d, exist_ok=True)
    except OSError:
        return None
    return d if os.access(d, os.W_OK) else None


def _jit_all(src: str) -> str:
    """Every top-level function of ``src`` decorated with ``@_jit``."""
    return "\n".join(("@_jit\n" + line) if line.startswith("def ") else line for line in src.split("\n"))


def _module_source(kernels: "KernelModule", sources: dict, native: set) -> str:
    parts = ["import math", "import numpy as np", "from numba import njit",
             "_jit = njit(cache=True)", "",
             _jit_all(_helpers_source())]
    for name, flat in sorted(kernels.constants.items()):
        parts.append(f"{name} = np.array({list(map(int, flat))!r}, dtype=np.int64)")
    for py in sorted(native):
        parts.append(_jit_all(sources[py]))
    return "\n".join(parts) + "\n"


def _load_module(text: str) -> tuple:
    """(namespace of the kernel module, its file or None, the names of its functions whose machine
    code is on disk).
    The module is a file named by the hash of its text, so numba's cache beside it is reused by every
    later build of the same model; without a usable cache directory it is executed in memory."""
    d = cache_dir()
    if d is not None:
        try:
            return _load_file(d, text)
        except (OSError, SyntaxError, ValueError, ImportError):
            pass  # an unwritable or damaged cache: the kernels are compiled in memory
    ns: dict = {}
    exec(compile(text.replace("njit(cache=True)", "njit(cache=False)"), "<uppaal kernels>", "exec"), ns)
    return ns, None, set()


def _load_file(d: str, text: str) -> tuple:
    import glob
    import hashlib
    import importlib.util
    import os
    import sys
    import tempfile

    import numba

    key = hashlib.sha256((numba.__version__ + "\n" + text).encode()).hexdigest()[:24]
    name = f"uppaal_kernels_{key}"
    path = os.path.join(d, name + ".py")
    try:
        with open(path, encoding="utf-8") as f:
            intact = f.read() == text
    except (OSError, UnicodeDecodeError):
        intact = False
    if not intact:  # absent, or damaged: written afresh (atomically)
        fd, tmp = tempfile.mkstemp(dir=d, suffix=".tmp")
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                f.write(text)
            os.replace(tmp, path)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise
    mod = sys.modules.get(name)
    if mod is None:  # registered: numba's cached code finds its module's globals by the module's name
        spec = importlib.util.spec_from_file_location(name, path)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        try:
            spec.loader.exec_module(mod)
        except BaseException:
            sys.modules.pop(name, None)
            raise
    index = glob.glob(os.path.join(d, "__pycache__", glob.escape(name) + ".*.nbi"))
    cached = {os.path.basename(f)[len(name) + 1:].rsplit("-", 1)[0] for f in index}
    return vars(mod), path, cached


def compile_native(module: ModuleCompiler, funcs: dict, entries: list,
                   budget: Optional[float] = None, state_funcs: Optional[dict] = None) -> NativeFunctions:
    """Kernels for the stateless functions ``funcs`` (python name -> Sym); wrappers for ``entries``
    (python names called from Python code).  The namespace is left unchanged: install the wrappers
    where the reference functions were.  ``budget``: CPU seconds of reference code before a wrapper
    turns to its kernel (0: at once).  Default: :data:`COLD_BUDGET`, or, for an entry whose machine
    code is cached, 0 with the kernel loaded now.

    ``state_funcs`` (python name -> Sym): functions that name state variables; each that qualifies
    otherwise (its state variables aggregates of int and bool leaves, its callees kernels) gets a
    kernel with those variables as array parameters, and a wrapper (an entry; no kernel calls it)."""
    import os
    import time

    import numba
    import numpy as np

    kernels = KernelModule(module)
    native = set(funcs)
    refused: dict = {}
    sources: dict = {}
    changed = True
    while changed:  # a function whose callee has no kernel has none either
        changed = False
        for py in sorted(native):
            s = funcs[py]
            try:
                fc = NativeFunctionCompiler(module, s, kernels, native)
                sources[py] = fc.function_source(s.decl, s.decl_scope)
            except (NativeUnsupported, EvaluationError) as e:
                refused[py] = str(e) or type(e).__name__
                native.discard(py)
                sources.pop(py, None)
                changed = True
    states: dict = {}  # python name -> ((state variable, type), ...)
    for py in sorted(state_funcs or {}):
        s = state_funcs[py]
        try:
            used: dict = {}
            fc = NativeFunctionCompiler(module, s, kernels, native, state=used)
            src = fc.function_source(s.decl, s.decl_scope)
        except (NativeUnsupported, EvaluationError) as e:
            refused[py] = str(e) or type(e).__name__
            continue
        sources[py] = src
        states[py] = tuple((g, t, g in fc.written) for g, t in used.items())
    wanted = [py for py in entries if py in native] + sorted(states)
    if not wanted:
        return NativeFunctions([], refused, {}, {})
    ns, path, on_disk = _load_module(_module_source(kernels, sources, native | set(states)))
    dispatchers = {py: ns[py] for py in sorted(native | set(states))}
    wrappers = {}
    preload = []
    for py in wanted:
        s = funcs[py] if py in funcs else state_funcs[py]
        b = budget
        if b is None:
            b = 0.0 if py in on_disk else COLD_BUDGET
            if py in on_disk:
                preload.append(py)
        mode = [1 if b <= 0 else 0]
        wns = {"_np": np, "_i64": np.int64, "_f64": np.float64, "_kernel": dispatchers[py], "_ref": module.ns[py],
               "_mode": mode, "_spent": [0.0], "_budget": [float(b)], "_clock": time.process_time,
               "_CompileError": numba.core.errors.NumbaError,
               "_flat": _flat_list, "_unflat": unflatten_value, "_TR": s.t, "_NS": module.ns}
        for k, (_, pt, _) in enumerate(s.params):
            wns[f"_T{k}"] = pt
        exec(compile(_wrapper_source(py, s.params, s.t, states.get(py, ())), f"<uppaal native {py}>", "exec"), wns)
        w = wns["_native"]
        w.__wrapped__ = module.ns[py]
        w.kernel = dispatchers[py]
        w.mode = mode
        wrappers[py] = w
    for py in preload:
        if py in states:
            _load_state_kernel(dispatchers[py], state_funcs[py].params, states[py])
        else:
            _load_kernel(wrappers[py], funcs[py].params)
    return NativeFunctions(sorted(native | set(states)), refused, dispatchers, wrappers, path, sorted(preload))


def _load_state_kernel(kernel, params, state) -> None:
    """Call a kernel that names state variables once on zero arrays (not through its wrapper, which
    would write the namespace), so that numba loads its cached machine code while the network is built."""
    import numpy as np

    args: list = []
    for _, pt, ref in params:
        if ref and pt.scalar:
            args += [np.zeros(1, np.float64 if pt.kind == "double" else np.int64), 0]
        elif pt.scalar:
            args.append(0.0 if pt.kind == "double" else 0)
        else:
            args.append(np.zeros(flat_size(pt), np.int64))
    args += [np.zeros(flat_size(t), np.int64) for _, t, _ in state]
    try:
        kernel(*args)
    except Exception:
        pass


def _load_kernel(w, params) -> None:
    """Call a wrapper once on default arguments, so that numba loads the kernel's cached machine code
    while the network is built (a stateless function: the call has no effect; whatever it returns or
    raises is dropped)."""
    args: list = []
    for _, pt, ref in params:
        v = default_value(pt)
        args += [[v], 0] if ref and pt.scalar else [v]
    try:
        w(*args)
    except Exception:
        pass


def _flat_list(t: VT, v) -> list:
    out: list = []
    flatten_value(t, v, out)
    return out
