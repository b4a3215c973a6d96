"""Compile UPPAAL declarations into a Python namespace: variables as module globals, functions as defs.

The declarations come typed by the language checker (:mod:`..lang.checker`): every declaration's type
(``declared``), every type name's (``resolved``) and every expression's (``type``) is the checker's, turned
into a value type by :func:`~.values.vt_of`; a tree the checker did not type is an internal error.
Declarations are processed in order (as UPPAAL scopes them): initialisers run at once, and each function
becomes one generated Python function.
"""
from __future__ import annotations

from typing import Optional

from ..lang.ast import Expr, FuncDecl, Stmt, TypedefDecl, VarDecl
from ..lang.types import INT as CHECKED_INT, _DOUBLE_CONST, _INT_CONST
from .analysis import (UNROLL, has_continue, ids_passed_by_ref, inlinable_body, is_increment,
                       read_only_parameters, writes)
from .expressions import LV, R, ExprCompiler, Scope, Sym, copy_code, declared, err, literal, pos_of, returned
from .runtime import EvaluationError, runtime_namespace
from .values import DOUBLE, INT32, VOID, VT, check_value, default_value


def builtin_scope() -> Scope:
    s = Scope()
    for n, v in _INT_CONST.items():
        s.names[n] = Sym("const", t=INT32.with_const(), value=v)
    for n, v in _DOUBLE_CONST.items():
        s.names[n] = Sym("const", t=DOUBLE.with_const(), value=v)
    return s


class ModuleCompiler:
    """Owns the namespace; compiles declarations one by one (``prefix`` separates templates)."""

    def __init__(self, ns: Optional[dict] = None, optimise: bool = True):
        self.optimise = optimise  # inline one-expression functions, range loops, unrolling
        self.ns = ns if ns is not None else runtime_namespace()
        self.ns["_G"] = self.ns
        self.ns.setdefault("_checkv", check_value)
        self.types: dict[VT, str] = {}
        self.counter = 0

    def fresh(self, base: str) -> str:
        self.counter += 1
        return f"{base}_{self.counter}"

    def type_ref(self, t: VT) -> str:
        name = self.types.get(t)
        if name is None:
            name = self.types[t] = self.fresh("_T")
            self.ns[name] = t
        return name

    def run(self, src: str, name: str):
        """Exec generated source defining ``name`` and return the object."""
        try:
            code = compile(src, f"<uppaal {name}>", "exec")
        except SyntaxError as e:  # pragma: no cover - a compiler bug
            raise EvaluationError(f"internal error compiling {name}: {e}\n{src}") from None
        exec(code, self.ns)
        return self.ns[name]

    # ------------------------------------------------------------- declarations
    def declare(self, decls: list, scope: Scope, prefix: str = "g_") -> None:
        for d in decls:
            if isinstance(d, TypedefDecl):
                continue  # the checker resolved the types that name it
            elif isinstance(d, VarDecl):
                self.declare_var(d, scope, prefix)
            elif isinstance(d, FuncDecl):
                self.declare_func(d, scope, prefix)
            else:
                err(d, f"'{type(d).__name__}' declarations cannot be evaluated")

    def declare_var(self, d: VarDecl, scope: Scope, prefix: str) -> None:
        fc = FunctionCompiler(self, None)
        t = declared(d)
        py = prefix + d.name
        base = t
        while base.kind == "array":
            base = base.elem
        if base.kind == "chan":  # a channel or an array of channels
            scope.names[d.name] = Sym("chan", py, t)
            return
        if d.init is not None:
            fc.const_only = False
            code = fc.init_code(d.init, t.unconst(), scope)
            value = self.run_expr(fc, code, d.name)
        else:
            if t.const:
                err(d, f"constant '{d.name}' has no initialiser")
            value = default_value(t)
        self.ns[py] = value
        if t.const and t.scalar:
            scope.names[d.name] = Sym("const", py, t, value)
        else:
            scope.names[d.name] = Sym("gvar", py, t)

    def run_expr(self, fc: "FunctionCompiler", code: str, what: str):
        name = self.fresh("_init")
        glob = f"    global {', '.join(sorted(fc.globals_written))}\n" if fc.globals_written else ""
        fn = self.run(f"def {name}():\n{glob}    return {code}\n", name)
        try:
            return fn()
        finally:
            del self.ns[name]

    def declare_func(self, d: FuncDecl, scope: Scope, prefix: str) -> None:
        ret = VOID if d.ret.base == "void" else declared(d.ret).unconst()
        params = []
        for p in d.params:
            pt = declared(p)
            if pt.kind in ("chan", "void"):
                err(p, f"parameters of type {pt.kind} cannot be evaluated")
            params.append((p.name, pt, p.ref))
        py = prefix.replace("g_", "f_", 1) if prefix.startswith("g_") else prefix + "f_"
        sym = Sym("func", py + d.name, ret, params=params, decl=d, decl_scope=scope)
        scope.names[d.name] = sym  # before the body: recursion
        fcomp = FunctionCompiler(self, sym)
        src = fcomp.function_source(d, scope)
        self.run(src, sym.py)
        if self.optimise:
            sym.pure, sym.nocopy = read_only_parameters(d, params, scope, bool(fcomp.globals_written))
            body = inlinable_body(d.body, params, scope)
            if body is not None:
                sym.inline = (body, scope)


class FunctionCompiler(ExprCompiler):
    """Statements of one function (or one initialiser / expression) as Python source lines."""

    def __init__(self, module: ModuleCompiler, func: Optional[Sym], const_only: bool = True):
        super().__init__(const_only=const_only)
        self.module = module
        self.func = func
        self.lines: list[str] = []
        self.used_names: set[str] = set()
        self.boxed: set[str] = set()

    def type_ref(self, t: VT) -> str:
        return self.module.type_ref(t)

    def folding_namespace(self) -> dict:
        return self.module.ns

    # --------------------------------------------------------------- constants
    def const_int(self, e: Expr, scope: Scope, what: str) -> int:
        saved = self.const_only
        self.const_only = True
        try:
            r = self.expr(e, scope)
        finally:
            self.const_only = saved
        if r.t.numeric_kind != "i":
            err(e, f"{what} must be an integer")
        if r.value is not None:
            return int(r.value)
        sub = FunctionCompiler(self.module, None)
        return int(self.module.run_expr(sub, self.need(r, pos_of(e)), what))

    def init_code(self, e: Expr, t: VT, scope: Scope) -> str:
        """Code of an initialiser (``{...}`` lists for arrays and structs)."""
        if e.kind != "initlist":
            return self.conv(self.expr(e, scope), t, e)
        if t.kind == "array":
            if len(e.args) != t.size:
                err(e, f"initialiser has {len(e.args)} elements, the array has {t.size}")
            return "[" + ", ".join(self.init_code(a, t.elem, scope) for a in e.args) + "]"
        if t.kind == "struct":
            if len(e.args) != len(t.fields):
                err(e, f"initialiser has {len(e.args)} elements, the struct has {len(t.fields)} fields")
            return "[" + ", ".join(self.init_code(a, ft, scope) for a, (_, ft) in zip(e.args, t.fields)) + "]"
        err(e, f"a list initialiser for a {t.describe()} value")

    # --------------------------------------------------------------- functions
    def local_name(self, name: str) -> str:
        py = f"l_{name}"
        n = 1
        while py in self.used_names:
            n += 1
            py = f"l_{name}_{n}"
        self.used_names.add(py)
        return py

    def function_source(self, d: FuncDecl, scope: Scope) -> str:
        self.const_only = False
        fs = Scope(scope)
        ids_passed_by_ref(d.body, scope, self.boxed)
        args, entry = [], []
        for pname, pt, ref in self.func.params:
            py = self.local_name(pname)
            if ref and pt.scalar:
                args += [f"{py}_c", f"{py}_k"]
                fs.names[pname] = Sym("sref", py, pt)
                continue
            args.append(py)
            if pname in self.boxed and pt.scalar:
                entry.append(f"{py} = [{py}]")
                fs.names[pname] = Sym("boxed", py, pt)
            else:
                fs.names[pname] = Sym("local", py, pt)
        body: list[str] = []
        self.lines = body
        for line in entry:
            self.emit(line, 1)
        self.stmt(d.body, fs, 1, in_loop=False)
        if self.func.t.kind != "void":
            self.emit(f"_noret({d.name!r}, {pos_of(d)})", 1)
        head = f"def {self.func.py}({', '.join(args)}):"
        glob = [f"    global {', '.join(sorted(self.globals_written))}"] if self.globals_written else []
        return "\n".join([head] + glob + (body or ["    pass"])) + "\n"

    def emit(self, line: str, ind: int) -> None:
        self.lines.append("    " * ind + line)

    def block(self, stmts, scope: Scope, ind: int, in_loop: bool) -> None:
        start = len(self.lines)
        for s in stmts:
            self.stmt(s, scope, ind, in_loop)
        if len(self.lines) == start:
            self.emit("pass", ind)

    def stmt(self, s: Stmt, scope: Scope, ind: int, in_loop: bool) -> None:
        k = s.kind
        if k == "block":
            self.block(s.body, Scope(scope), ind, in_loop)
        elif k == "empty":
            self.emit("pass", ind)
        elif k == "expr":
            self.expr_stmt(s.expr, scope, ind)
        elif k == "decl":
            self.local_decls(s.body, scope, ind)
        elif k == "if":
            self.emit(f"if {self.truth(self.expr(s.expr, scope), s.expr)}:", ind)
            self.block(s.body, Scope(scope), ind + 1, in_loop)
            if s.extra is not None:
                self.emit("else:", ind)
                self.block([s.extra], Scope(scope), ind + 1, in_loop)
        elif k == "while":
            self.emit(f"while {self.truth(self.expr(s.expr, scope), s.expr)}:", ind)
            self.block(s.body, Scope(scope), ind + 1, True)
        elif k == "do":
            cond = self.truth(self.expr(s.expr, scope), s.expr)
            if has_continue(s.body[0]):
                flag = self.temp("_first")
                self.emit(f"{flag} = True", ind)
                self.emit(f"while {flag} or {cond}:", ind)
                self.emit(f"{flag} = False", ind + 1)
                self.block(s.body, Scope(scope), ind + 1, True)
            else:
                self.emit("while True:", ind)
                self.block(s.body, Scope(scope), ind + 1, True)
                self.emit(f"if not {cond}:", ind + 1)
                self.emit("break", ind + 2)
        elif k == "for":
            self.for_stmt(s, scope, ind)
        elif k == "forrange":
            name, ts, line, col = s.extra
            t = declared(ts)
            if t.kind != "int":
                err(s, "'for (i : T)' needs a bounded integer type")
            inner = Scope(scope)
            py = self.local_name(name)
            inner.names[name] = Sym("local", py, t.with_const())
            self.emit(f"for {py} in range({t.lo}, {t.hi + 1}):", ind)
            self.block(s.body, inner, ind + 1, True)
        elif k == "return":
            self.return_stmt(s, scope, ind)
        elif k in ("break", "continue"):
            if not in_loop:
                err(s, f"'{k}' outside a loop")
            self.emit(k, ind)
        else:
            err(s, f"'{k}' statements cannot be evaluated")

    def counted_loop(self, s: Stmt, scope: Scope, ind: int) -> bool:
        """``for (i = a; i < N; i++)`` with a constant ``N`` and a local ``i`` the body does not write:
        a Python ``range`` loop in which ``i`` has the refined type int[a, N-1]."""
        init, step = s.extra
        cond = s.expr
        if cond is None or cond.kind != "binary" or cond.op not in ("<", "<=") or cond.args[0].kind != "id":
            return False
        name = cond.args[0].value
        sym = scope.lookup(name)
        if sym is None or sym.kind != "local" or sym.t.kind != "int" or sym.t.const:
            return False
        if not is_increment(step, name) or (init is not None and not (
                init.kind == "assign" and init.op == "=" and init.args[0].kind == "id" and init.args[0].value == name)):
            return False
        if writes(s.body[0], name):
            return False
        end = self.expr(cond.args[1], scope)
        if end.value is None or end.t.numeric_kind != "i":
            return False
        stop = int(end.value) + (1 if cond.op == "<=" else 0)
        if not sym.t.lo <= stop <= sym.t.hi:
            return False
        lo = sym.t.lo
        if init is not None:
            a = self.expr(init.args[1], scope)
            self.emit(f"{sym.py} = {self.conv(a, sym.t, init)}", ind)
            if a.t.numeric_kind == "i" and not a.unchecked:
                lo = max(lo, a.t.lo)
            body = s.body[0]
            if a.value is not None and stop - int(a.value) <= UNROLL and not has_continue(body) \
                    and not has_continue(body, "break"):
                for v in range(int(a.value), stop):  # unrolled: the counter is a constant in each copy
                    inner = Scope(scope)
                    inner.names[name] = Sym("const", sym.py, VT("int", v, v, const=True), v)
                    self.block([body], inner, ind, True)
                if int(a.value) < stop:
                    self.emit(f"{sym.py} = {stop}", ind)
                return True
        self.emit(f"for {sym.py} in range({sym.py}, {stop}):", ind)
        inner = Scope(scope)
        if lo <= stop - 1:
            inner.names[name] = Sym("local", sym.py, VT("int", lo, stop - 1, const=True))
        self.block([s.body[0]], inner, ind + 1, True)
        self.emit("else:", ind)
        self.emit(f"if {sym.py} < {stop}:", ind + 1)
        self.emit(f"{sym.py} = {stop}", ind + 2)
        return True

    def for_stmt(self, s: Stmt, scope: Scope, ind: int) -> None:
        if self.module.optimise and self.counted_loop(s, scope, ind):
            return
        init, step = s.extra
        inner = Scope(scope)
        if init is not None:
            self.expr_stmt(init, inner, ind)
        cond = "True" if s.expr is None else self.truth(self.expr(s.expr, inner), s.expr)
        body = s.body[0]
        if step is not None and has_continue(body):
            flag = self.temp("_first")
            self.emit(f"{flag} = True", ind)
            self.emit("while True:", ind)
            self.emit(f"if {flag}:", ind + 1)
            self.emit(f"{flag} = False", ind + 2)
            self.emit("else:", ind + 1)
            self.expr_stmt(step, inner, ind + 2)
            self.emit(f"if not {cond}:", ind + 1)
            self.emit("break", ind + 2)
            self.block([body], Scope(inner), ind + 1, True)
            return
        self.emit(f"while {cond}:", ind)
        self.block([body], Scope(inner), ind + 1, True)
        if step is not None:
            self.expr_stmt(step, inner, ind + 1)

    def return_stmt(self, s: Stmt, scope: Scope, ind: int) -> None:
        ret = self.func.t if self.func is not None else VOID
        if s.expr is None:
            if ret.kind != "void":
                err(s, "'return' without a value in a function returning a value")
            self.emit("return", ind)
            return
        r = self.expr(s.expr, scope)
        if ret.kind == "void":
            err(s, "'return' with a value in a void function")
        if ret.kind == "bool" and r.t.numeric_kind == "i" and r.t.kind != "bool":
            self.emit(f"return (True if {self.need(r, pos_of(s.expr))} else False)", ind)
            return
        self.emit(f"return {self.conv(r, returned(ret), s.expr)}", ind)

    def local_decls(self, decls, scope: Scope, ind: int) -> None:
        for d in decls:
            if isinstance(d, TypedefDecl):
                continue  # the checker resolved the types that name it
            if not isinstance(d, VarDecl):
                err(d, "only variables and types can be declared inside a function")
            t = declared(d)
            if t.kind in ("chan", "void"):
                err(d, f"local variables of type {t.kind} cannot be evaluated")
            if d.init is not None:
                code = self.init_code(d.init, t.unconst(), scope)
            else:
                code = copy_code(t, self.type_default(t)) if not t.scalar else literal(default_value(t), t)
            py = self.local_name(d.name)
            if d.name in self.boxed and t.scalar:
                self.emit(f"{py} = [{code}]", ind)
                scope.names[d.name] = Sym("boxed", py, t)
            else:
                self.emit(f"{py} = {code}", ind)
                scope.names[d.name] = Sym("local", py, t)

    def type_default(self, t: VT) -> str:
        name = self.module.fresh("_D")
        self.module.ns[name] = default_value(t)
        return name

    # ------------------------------------------------------------ assignments
    def expr_stmt(self, e: Expr, scope: Scope, ind: int) -> None:
        if e.kind == "comma":
            for x in e.args:
                self.expr_stmt(x, scope, ind)
            return
        if e.kind == "assign" or (e.kind in ("prefix", "postfix")):
            op = e.op if e.kind == "assign" else e.op[0] + "="
            rhs = e.args[1] if e.kind == "assign" else Expr(e.line, e.col, "int", value=1, type=CHECKED_INT)
            lv = self.lvalue(e.args[0], scope)
            target = self.place(lv, ind)
            value = self.assigned_value(lv, target, op, self.expr(rhs, scope), e)
            if lv.t.scalar:
                self.emit(f"{target} = {value}", ind)
            else:
                self.emit(f"{target}[:] = {value}", ind)
            return
        self.emit(self.expr(e, scope).code, ind)

    def place(self, lv: LV, ind: int) -> str:
        """A Python target for ``lv``, evaluating a complex container and key once (statements)."""
        if lv.kind == "name":
            return lv.name
        if lv.simple:
            return f"{lv.container}[{lv.key}]"
        c, kk = self.temp("_c"), self.temp("_k")
        self.emit(f"{c} = {lv.container}", ind)
        self.emit(f"{kk} = {lv.key}", ind)
        return f"{c}[{kk}]"

    def assigned_value(self, lv: LV, target: str, op: str, rhs: R, node: Expr) -> str:
        if op == "=":
            return self.conv(rhs, lv.t.unconst(), node)
        if not lv.t.scalar:
            err(node, f"operator '{op}' on a {lv.t.describe()} value")
        return self.conv(self.binop(op[:-1], R(target, lv.t, atom=True), rhs, node), lv.t.unconst(), node)

    def x_assign(self, e, scope) -> R:
        """An assignment used as a value (nested): walrus or ``_set``."""
        lv = self.lvalue(e.args[0], scope)
        return self.assign_expr(lv, e.op, self.expr(e.args[1], scope), e)

    def assign_expr(self, lv: LV, op: str, rhs: R, node) -> R:
        if lv.kind == "name":
            value = self.assigned_value(lv, lv.name, op, rhs, node)
            if lv.t.scalar:
                return R(f"({lv.name} := {value})", lv.t.unconst())
            return R(f"_aset({lv.name}, {value})", lv.t.unconst())
        c, kk = self.temp("_c"), self.temp("_k")
        value = self.assigned_value(lv, f"{c}[{kk}]", op, rhs, node)
        if lv.t.scalar:
            return R(f"_set(({c} := {lv.container}), ({kk} := {lv.key}), {value})", lv.t.unconst())
        return R(f"(({c} := {lv.container}), ({kk} := {lv.key}), _aset({c}[{kk}], {value}))[-1]", lv.t.unconst())

    def x_prefix(self, e, scope) -> R:
        lv = self.lvalue(e.args[0], scope)
        return self.assign_expr(lv, e.op[0] + "=", R("1", INT32, atom=True, value=1), e)

    def x_postfix(self, e, scope) -> R:
        lv = self.lvalue(e.args[0], scope)
        if not lv.t.scalar:
            err(e, f"operator '{e.op}' on a {lv.t.describe()} value")
        old = self.temp()
        one = R("1", INT32, atom=True, value=1)
        value = self.conv(self.binop(e.op[0], R(old, lv.t, atom=True), one, e), lv.t.unconst(), e)
        if lv.kind == "name":
            return R(f"(({old} := {lv.name}), ({lv.name} := {value}))[0]", lv.t.unconst())
        c, kk = self.temp("_c"), self.temp("_k")
        return R(f"(({c} := {lv.container}), ({kk} := {lv.key}), ({old} := {c}[{kk}]), "
                 f"_set({c}, {kk}, {value}))[2]", lv.t.unconst())


__all__ = ["FunctionCompiler", "ModuleCompiler", "builtin_scope"]
