"""Syntax and type checker for UPPAAL 5 ``nta`` models."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Optional

from ...errors import InputError
from . import parser as P
from .ast import Dim, Expr, FuncDecl, Instantiation, Stmt, SystemDecl, TypeSpec, TypedefDecl, VarDecl, iter_exprs
from .model import Model, ModelXmlError, Template, read_model
from .types import (BOOL, DOUBLE, ERROR, INT, INTLIKE, NUMERIC, RATE, STRING, VOID, Scope,
                    Symbol, Type, assignable, builtin_scope, describe, same_type)


class UppaalModelError(InputError):
    """The UPPAAL model has syntax or type errors."""


@dataclass(frozen=True)
class Diagnostic:
    severity: str  # "error" or "warning"
    where: str  # place in the XML, e.g. "template Car, transition id3, guard"
    line: int  # position inside the text of that place (1-based; 0 if unknown)
    column: int
    message: str
    file_line: int = 0  # the position in the XML file (0 if unknown; column 0: the element's line only)
    file_column: int = 0

    def located(self, path: str) -> str:
        """``file:line:col: severity: where: message`` (the element's text position when the file's is unknown)."""
        msg = self.message.replace("\n", " ")
        if self.file_line:
            return f"{path}:{self.file_line}:{self.file_column or 1}: {self.severity}: {self.where}: {msg}"
        pos = f":{self.line}:{self.column}" if self.line else ""
        return f"{path}: {self.severity}: {self.where}{pos}: {msg}"

    def __str__(self) -> str:
        pos = f":{self.line}:{self.column}" if self.line else ""
        return f"{self.severity}: {self.where}{pos}: {self.message}"


@dataclass(frozen=True)
class CheckedTemplate:
    """One template's syntax trees after checking: every expression in them carries its type."""

    name: str
    parameters: tuple  # VarDecl
    declarations: tuple  # VarDecl, TypedefDecl, FuncDecl
    #: (element id, label kind, tree): an invariant, guard or probability is an Expr, an assignment a list
    #: of Expr, a synchronisation (channel Expr, "!" or "?"), a select a list of (name, TypeSpec, line, col)
    labels: tuple
    locations: tuple  # location names (ids where unnamed)
    scope: Scope = field(repr=False)


@dataclass(frozen=True)
class CheckedModel:
    """A model's syntax trees as the checker typed them, and the scopes it typed them in."""

    declarations: tuple
    templates: tuple  # CheckedTemplate
    system: tuple  # the system declaration: variables, instantiations and the system line
    processes: tuple  # (process name, template name) for each name a query may use
    scope: Scope = field(repr=False)  # the global scope
    type_names: frozenset = frozenset()  # the type names the global declarations define

    def template(self, name: str) -> Optional[CheckedTemplate]:
        return next((t for t in self.templates if t.name == name), None)

    def exprs(self):
        """Every expression of the model (declarations, function bodies and labels)."""
        yield from iter_exprs(list(self.declarations))
        for t in self.templates:
            yield from iter_exprs([list(t.parameters), list(t.declarations), [lb[2] for lb in t.labels]])
        yield from iter_exprs(list(self.system))


@dataclass
class CheckResult:
    diagnostics: list = field(default_factory=list)
    #: the typed syntax trees (None when the document could not be read)
    model: Optional[CheckedModel] = None

    @property
    def errors(self) -> list:
        return [d for d in self.diagnostics if d.severity == "error"]

    @property
    def warnings(self) -> list:
        return [d for d in self.diagnostics if d.severity == "warning"]

    @property
    def ok(self) -> bool:
        return not self.errors

    def raise_if_errors(self) -> None:
        errs = self.errors
        if errs:
            first = str(errs[0]).replace("\n", " ")
            more = f" (and {len(errs) - 1} more errors)" if len(errs) > 1 else ""
            raise UppaalModelError(f"UPPAAL model check failed: {first}{more}")


def check_model(source) -> CheckResult:
    """Check an UPPAAL model given as a path or as XML text."""
    res = CheckResult()
    try:
        model = read_model(source)
    except ModelXmlError as e:
        res.diagnostics.append(Diagnostic("error", "XML document", e.line, e.col, e.message, e.line, e.col))
        return res
    except OSError as e:
        res.diagnostics.append(Diagnostic("error", "XML document", 0, 0,
                                          f"cannot read model: {e.strerror or e}"))
        return res
    res.model = Checker(res.diagnostics).check(model)
    if model.source is not None:
        res.diagnostics[:] = [locate_diagnostic(d, model) for d in res.diagnostics]
    return res


def query_scope(model: Model) -> CheckedModel:
    """``model`` (as read) checked and typed: the scopes its queries are typed in (a network built from the
    model keeps those it was compiled from, :attr:`~..verify.network.Network.checked`)."""
    return Checker([]).check(model)


def check_property(model: CheckedModel, e: Expr) -> list:
    """Type the state property ``e`` of a query in the scope of the checked ``model`` (its global
    declarations, its processes' locations and variables as ``P.loc`` / ``P.x``, and ``deadlock``): every
    node gets its type; the problems are returned as diagnostics at the query's line:column."""
    diags: list = []
    checker = Checker(diags)
    checker.where = "query"
    scope = Scope(model.scope, "query")
    for pname, tname in model.processes:
        tmpl = model.template(tname)
        if tmpl is not None and model.scope.lookup(pname) is None:
            scope.add(Symbol(pname, "process", value=tmpl))
    if scope.lookup("deadlock") is None:
        scope.add(Symbol("deadlock", "var", BOOL.with_(const=True)))
    checker.expr(e, scope)
    return diags


def types_name_locals(template: CheckedTemplate, scope: Scope) -> bool:
    """Whether a type written in ``template`` (an integer range, an array or scalar size) names one of the
    template's own names (a parameter or a local constant, whose value an instance gives) or anything
    not declared in ``scope`` (the global scope).  If not, every instance has the types the template was
    checked with."""
    stack = [list(template.parameters), list(template.declarations), [lb[2] for lb in template.labels]]
    while stack:
        n = stack.pop()
        if isinstance(n, (list, tuple)):
            stack.extend(n)
        elif isinstance(n, (TypeSpec, Dim)):
            sizes = [n.expr] if isinstance(n, Dim) else [*(n.range or ()), n.size]
            for e in iter_exprs([x for x in sizes if x is not None]):
                if e.kind == "id" and (e.value in template.scope.symbols or scope.lookup(e.value) is None):
                    return True
            stack.extend(getattr(n, f.name) for f in dataclasses.fields(n) if f.name not in ("range", "size", "expr"))
        elif isinstance(n, (Expr, Stmt, VarDecl, TypedefDecl, FuncDecl)):
            stack.extend(getattr(n, f.name) for f in dataclasses.fields(n))
    return False


def check_instance(model: CheckedModel, template: Template, value_of=None,
                   evaluation: bool = False) -> tuple[CheckedTemplate, list]:
    """``template`` typed for one instance in the global scope of the checked ``model``: fresh trees of its
    parameters, declarations and labels, the constant parameters given their values by ``value_of``
    (see :meth:`Checker.template_scope`), so that the types depending on them have their ranges and
    sizes.  Returns (the typed template, its diagnostics)."""
    diags: list = []
    checker = Checker(diags, model.scope, model.type_names, evaluation)
    _, ct = checker.check_template(template, set(model.type_names), value_of)
    return ct, diags


def locate_diagnostic(d: Diagnostic, model) -> Diagnostic:
    """``d`` with its absolute position in the XML file (``model``: as read), from the place it names."""
    origin, line = _place_origin(d.where, model)
    if origin is not None and d.line:
        fl, fc = model.source.position(origin, d.line, d.column or 1)
        return dataclasses.replace(d, file_line=fl, file_column=fc)
    if line:
        return dataclasses.replace(d, file_line=line, file_column=0)
    return d


def _place_origin(where: str, model) -> tuple[Optional[int], int]:
    """(text offset, element line) of the place a diagnostic names (see Checker.where)."""
    src = model.source
    if where == "global declaration":
        return model.declaration_origin, 0
    if where == "system declaration":
        return model.system_origin, 0
    if not where.startswith("template "):
        return None, 0
    parts = where[len("template "):].split(", ")
    tm = next((t for t in model.templates if (t.name or "?") == parts[0]), None)
    if tm is None:
        return None, 0
    if len(parts) == 1:
        return None, tm.xml_line or 0
    if parts[1] == "parameter":
        return tm.parameter_origin, tm.xml_line or 0
    if parts[1] == "declaration":
        return tm.declaration_origin, tm.xml_line or 0
    item = None
    if parts[1].startswith("location "):
        lid = parts[1][len("location "):].split(" ")[0]
        item = next((loc for loc in tm.locations if loc.id == lid), None)
    elif parts[1].startswith("transition "):
        tid = parts[1][len("transition "):]
        item = next((tr for tr in tm.transitions if tr.id == tid), None)
    if item is None:
        return None, tm.xml_line or 0
    if len(parts) >= 3:
        kind = parts[-1]
        label = next((lb for lb in item.labels if lb.kind == kind), None)
        if label is not None:
            return label.origin, label.xml_line or 0
    return None, item.xml_line or 0


class _Abort(Exception):
    pass


def _root_name(e: Expr) -> str:
    while e.kind in ("index", "member") and e.args:
        e = e.args[0]
    return e.value if e.kind == "id" else ""


def _show(e: Expr) -> str:
    if e.kind == "id":
        return e.value
    if e.kind == "index":
        return _show(e.args[0]) + "[...]"
    if e.kind == "member":
        return _show(e.args[0]) + "." + e.value
    return "expression"


class Checker:
    """``scope``/``type_names``: go on in the global scope (and with the type names) of a model checked
    before (see :func:`check_instance`); by default a fresh global scope.  ``evaluation``: type the trees
    for the evaluator, which accepts ``min`` and ``max`` of two numbers (its extension; not among UPPAAL's
    documented built-ins) and checks constant array indices when (and only if) they are evaluated."""

    def __init__(self, diags: list, scope: Optional[Scope] = None, type_names=(), evaluation: bool = False):
        self.diags = diags
        self.evaluation = evaluation
        self.where = ""
        self.allow_deriv = False
        self.ret_type: Optional[Type] = None
        self.global_scope = scope if scope is not None else Scope(builtin_scope(), "global")
        self.type_names: set = set(type_names)

    # -- reporting ------------------------------------------------------------------
    def error(self, node, message: str) -> None:
        line, col = (node.line, node.col) if node is not None else (0, 0)
        self.diags.append(Diagnostic("error", self.where, line, col, message))

    def warning(self, node, message: str) -> None:
        line, col = (node.line, node.col) if node is not None else (0, 0)
        self.diags.append(Diagnostic("warning", self.where, line, col, message))

    def syntax(self, e: P.ParseError) -> None:
        self.diags.append(Diagnostic("error", self.where, e.line, e.col, f"syntax error: {e.message}"))

    # -- driver ------------------------------------------------------------------------
    def check(self, m: Model) -> CheckedModel:
        self.where = "global declaration"
        declarations = self.check_decl_text(m.declaration, self.global_scope)
        global_types = set(self.type_names)

        templates: dict[str, tuple[Template, list]] = {}
        checked = []
        for t in m.templates:
            self.where = f"template {t.name or '?'}"
            if not t.name:
                self.error(None, "template has no name")
            elif t.name in templates:
                self.error(None, f"duplicate template name '{t.name}'")
            params, ct = self.check_template(t, global_types)
            templates.setdefault(t.name, (t, params))
            checked.append(ct)

        self.type_names = set(global_types)
        self.where = "system declaration"
        system, processes = self.check_system(m.system, templates)
        return CheckedModel(tuple(declarations), tuple(checked), tuple(system), tuple(processes),
                            self.global_scope, frozenset(global_types))

    def check_decl_text(self, text: str, scope: Scope, system: bool = False) -> list:
        """The declarations of ``text``, declared into ``scope`` (instantiations and system lines are only
        returned)."""
        try:
            decls, names = P.parse_declarations(text, self.type_names, system=system)
        except P.ParseError as e:
            self.syntax(e)
            return []
        self.type_names = set(names)
        for d in decls:
            if not isinstance(d, (Instantiation, SystemDecl)):
                self.declare(d, scope)
        return decls

    # -- declarations ---------------------------------------------------------------------
    def declare(self, d, scope: Scope, is_param: bool = False) -> None:
        if isinstance(d, TypedefDecl):
            t = self.apply_dims(self.resolve_type(d.type, scope), d.dims, scope)
            d.declared = t.with_(name=d.name) if not t.name else t
            self.add_symbol(scope, Symbol(d.name, "type", d.declared, line=d.line, col=d.col), d)
        elif isinstance(d, FuncDecl):
            self.declare_function(d, scope)
        elif isinstance(d, VarDecl):
            self.declare_var(d, scope, is_param)

    def add_symbol(self, scope: Scope, sym: Symbol, node) -> None:
        if sym.name in scope.symbols:
            self.error(node, f"redeclaration of '{sym.name}'")
            return
        scope.add(sym)

    def declare_var(self, d: VarDecl, scope: Scope, is_param: bool = False) -> Symbol:
        base = self.resolve_type(d.type, scope)
        t = self.apply_dims(base, d.dims, scope)
        if t.kind == "void":
            self.error(d, f"variable '{d.name}' declared void")
            t = ERROR
        d.declared = t
        sym = Symbol(d.name, "var", t, line=d.line, col=d.col)
        if d.init is not None:
            if t.kind == "chan" or (t.kind == "array" and self.leaf(t).kind == "chan"):
                self.error(d.init, f"channel '{d.name}' cannot have an initialiser")
            else:
                self.check_init(t, d.init, scope, d.name)
                if t.const:
                    sym.value = self.const_value(d.init, scope)
        elif t.const and not is_param and t.kind not in ("error",):
            self.error(d, f"constant '{d.name}' has no initialiser")
        self.add_symbol(scope, sym, d)
        return sym

    @staticmethod
    def leaf(t: Type) -> Type:
        while t.kind == "array":
            t = t.elem
        return t

    def declare_function(self, f: FuncDecl, scope: Scope) -> None:
        ret = self.resolve_type(f.ret, scope)
        fscope = Scope(scope, f.name)
        params = []
        for p in f.params:
            sym = self.declare_var(p, fscope, is_param=True)
            params.append((p.name, sym.type, p.ref))
        fsym = Symbol(f.name, "func", ret=ret, params=params, line=f.line, col=f.col)
        self.add_symbol(scope, fsym, f)  # before the body: recursion
        saved = self.ret_type
        self.ret_type = ret
        try:
            self.check_stmt(f.body, fscope, new_scope=False)
        finally:
            self.ret_type = saved

    def resolve_type(self, ts: TypeSpec, scope: Scope) -> Type:
        """The type ``ts`` names, stored as ``ts.resolved``."""
        t = ts.resolved = self._resolve_type(ts, scope)
        return t

    def _resolve_type(self, ts: TypeSpec, scope: Scope) -> Type:
        pre = set(ts.prefixes)
        if ts.base == "name":
            sym = scope.lookup(ts.name)
            if sym is None:
                self.error(ts, f"unknown type '{ts.name}'")
                return ERROR
            if sym.kind != "type":
                self.error(ts, f"'{ts.name}' is not a type")
                return ERROR
            t = sym.type
        elif ts.base == "int":
            t = Type("int")
            if ts.range:
                lo = self.const_int(ts.range[0], scope, "integer range bound")
                hi = self.const_int(ts.range[1], scope, "integer range bound")
                if lo is not None and hi is not None:
                    if lo > hi:
                        self.error(ts, f"empty integer range [{lo},{hi}]")
                    t = Type("int", lo, hi)
        elif ts.base == "scalar":
            n = self.const_int(ts.size, scope, "scalar size")
            t = Type("scalar", 0, None if n is None else n - 1)
        elif ts.base == "struct":
            fields = {}
            for fd in ts.fields:
                ft = self.apply_dims(self.resolve_type(fd.type, scope), fd.dims, scope)
                if fd.name in fields:
                    self.error(fd, f"duplicate struct field '{fd.name}'")
                fields[fd.name] = ft
            t = Type("struct", fields=fields)
        else:
            t = {"bool": BOOL, "double": DOUBLE, "clock": Type("clock"), "chan": Type("chan"),
                 "void": VOID}[ts.base]
        if "hybrid" in pre and t.kind != "clock":
            self.error(ts, "'hybrid' applies only to clocks")
        if ("broadcast" in pre or "urgent" in pre) and t.kind != "chan":
            self.error(ts, "'broadcast'/'urgent' apply only to channels")
        if pre:
            t = t.with_(const=t.const or "const" in pre, hybrid=t.hybrid or "hybrid" in pre,
                        broadcast=t.broadcast or "broadcast" in pre,
                        urgent=t.urgent or "urgent" in pre, meta=t.meta or "meta" in pre)
        return t

    def apply_dims(self, t: Type, dims: list, scope: Scope) -> Type:
        for dim in reversed(dims):
            size = None
            if dim.type is not None:
                it = self.resolve_type(dim.type, scope)
                if it.kind == "error":
                    pass
                elif not it.bounded:
                    self.error(dim, f"array dimension type {describe(it)} is not bounded")
                elif it.hi is not None and it.lo is not None:
                    size = it.hi - it.lo + 1
            else:
                size = self.const_int(dim.expr, scope, "array size")
                if size is not None and size < 0:
                    self.error(dim, f"array size must not be negative, got {size}")
                elif size == 0:
                    self.warning(dim, "array of size 0")
            t = Type("array", elem=t, size=size, const=t.const)
        return t

    def check_init(self, target: Type, init: Expr, scope: Scope, name: str) -> None:
        if init.kind == "initlist":
            init.type = target
            if target.kind == "array":
                if target.size is not None and len(init.args) > target.size:
                    self.error(init, f"too many initialisers for '{name}': array of size {target.size} "
                                     f"given {len(init.args)}")
                for item in init.args:
                    self.check_init(target.elem, item, scope, name)
            elif target.kind == "struct":
                fields = list(target.fields.items())
                if len(init.args) > len(fields):
                    self.error(init, f"too many initialisers for '{name}': struct has {len(fields)} "
                                     f"fields, given {len(init.args)}")
                for item, (_, ft) in zip(init.args, fields):
                    self.check_init(ft, item, scope, name)
            elif target.kind != "error":
                self.error(init, f"initialiser list for '{name}' of non-aggregate type {describe(target)}")
            return
        t = self.expr(init, scope)
        if not assignable(target, t):
            self.error(init, f"cannot initialise '{name}' of type {describe(target)} with {describe(t)}")

    # -- constants ---------------------------------------------------------------------
    def const_int(self, e: Optional[Expr], scope: Scope, what: str) -> Optional[int]:
        if e is None:
            return None
        t = self.expr(e, scope)
        if t.kind not in INTLIKE:
            self.error(e, f"{what} must be an integer, got {describe(t)}")
            return None
        v = self.const_value(e, scope)
        if v is None:
            return None
        if isinstance(v, float):
            return int(v)
        return int(v)

    def const_value(self, e: Expr, scope: Scope):
        """Compile-time value of ``e`` or None when unknown."""
        try:
            return self._cv(e, scope)
        except (_Abort, ZeroDivisionError, OverflowError, TypeError, ValueError, RecursionError):
            return None

    def _cv(self, e: Expr, scope: Scope):
        k = e.kind
        if k in ("int", "double", "bool"):
            return e.value
        if k == "id":
            sym = scope.lookup(e.value)
            if sym is None or sym.kind != "var" or not sym.type.const or sym.value is None:
                raise _Abort
            return sym.value
        if k == "unary":
            v = self._cv(e.args[0], scope)
            return {"-": lambda: -v, "+": lambda: v, "!": lambda: not v, "~": lambda: ~int(v)}[e.op]()
        if k == "ternary":
            return self._cv(e.args[1] if self._cv(e.args[0], scope) else e.args[2], scope)
        if k == "binary":
            a = self._cv(e.args[0], scope)
            b = self._cv(e.args[1], scope)
            op = e.op
            if op == "/":
                if isinstance(a, float) or isinstance(b, float):
                    return a / b
                q = abs(a) // abs(b)
                return q if (a >= 0) == (b >= 0) else -q
            if op == "%":
                return int(a) - int(b) * int(a / b)
            fn = {"+": lambda: a + b, "-": lambda: a - b, "*": lambda: a * b,
                  "<<": lambda: a << b, ">>": lambda: a >> b, "&": lambda: a & b,
                  "|": lambda: a | b, "^": lambda: a ^ b, "==": lambda: a == b,
                  "!=": lambda: a != b, "<": lambda: a < b, "<=": lambda: a <= b,
                  ">": lambda: a > b, ">=": lambda: a >= b, "&&": lambda: bool(a and b),
                  "||": lambda: bool(a or b)}.get(op)
            if fn is None:
                raise _Abort
            return fn()
        raise _Abort

    # -- statements ---------------------------------------------------------------------
    def check_stmt(self, s: Stmt, scope: Scope, new_scope: bool = True) -> None:
        k = s.kind
        if k == "block":
            inner = Scope(scope) if new_scope else scope
            for st in s.body:
                self.check_stmt(st, inner)
        elif k == "decl":
            for d in s.body:
                if isinstance(d, FuncDecl):
                    self.error(d, f"function '{d.name}' defined inside a function")
                else:
                    self.declare(d, scope)
        elif k == "expr":
            self.expr(s.expr, scope)
        elif k in ("if", "while", "do"):
            self.condition(s.expr, scope, f"'{k}' condition")
            for b in s.body:
                self.check_stmt(b, scope)
            if k == "if" and s.extra is not None:
                self.check_stmt(s.extra, scope)
        elif k == "for":
            init, step = s.extra
            if init is not None:
                self.expr(init, scope)
            if s.expr is not None:
                self.condition(s.expr, scope, "'for' condition")
            if step is not None:
                self.expr(step, scope)
            self.check_stmt(s.body[0], scope)
        elif k == "forrange":
            name, ts, line, col = s.extra
            inner = Scope(scope)
            self.bound_var(inner, name, ts, line, col, "'for' range")
            self.check_stmt(s.body[0], inner)
        elif k == "return":
            rt = self.ret_type
            if s.expr is None:
                if rt is not None and rt.kind not in ("void", "error"):
                    self.error(s, f"return without a value in function returning {describe(rt)}")
            else:
                t = self.expr(s.expr, scope)
                if rt is not None and rt.kind == "void":
                    self.error(s.expr, "return with a value in a void function")
                elif rt is not None and not assignable(rt.with_(const=False), t):
                    self.error(s.expr, f"cannot return {describe(t)} from function returning {describe(rt)}")

    def bound_var(self, scope: Scope, name: str, ts: TypeSpec, line: int, col: int, what: str) -> None:
        t = self.resolve_type(ts, scope)
        if t.kind != "error" and not t.bounded:
            self.diags.append(Diagnostic("error", self.where, line, col,
                                         f"{what} variable '{name}' must have a bounded integer or "
                                         f"scalar type, got {describe(t)}"))
        scope.add(Symbol(name, "var", t.with_(const=True), line=line, col=col))

    def condition(self, e: Expr, scope: Scope, what: str) -> None:
        t = self.expr(e, scope)
        if t.kind not in INTLIKE and t.kind != "error":
            self.error(e, f"{what} must be boolean, got {describe(t)}")

    # -- expressions -------------------------------------------------------------------------
    def expr(self, e: Expr, scope: Scope) -> Type:
        t, _ = self.typed(e, scope)
        return t

    def typed(self, e: Expr, scope: Scope) -> tuple[Type, bool]:
        """(type, is_lvalue) of ``e``, stored as ``e.type``; reports problems and returns ERROR on failure."""
        t, lv = self._typed(e, scope)
        e.type = t
        return t, lv

    def _typed(self, e: Expr, scope: Scope) -> tuple[Type, bool]:
        k = e.kind
        if k == "int":
            return INT, False
        if k == "double":
            return DOUBLE, False
        if k == "bool":
            return BOOL, False
        if k == "string":
            return STRING, False
        if k == "id":
            sym = scope.lookup(e.value)
            if sym is None:
                self.error(e, f"undeclared identifier '{e.value}'")
                return ERROR, True
            if sym.kind == "var":
                return sym.type, True
            what = {"func": "function", "builtin": "function", "type": "type",
                    "template": "template", "process": "process"}.get(sym.kind, sym.kind)
            self.error(e, f"{what} '{e.value}' used as a value")
            return ERROR, False
        if k == "initlist":
            self.error(e, "initialiser list not allowed here")
            return ERROR, False
        if k == "comma":
            t = ERROR
            for a in e.args:
                t = self.expr(a, scope)
            return t, False
        if k == "index":
            bt, lv = self.typed(e.args[0], scope)
            it = self.expr(e.args[1], scope)
            if it.kind not in INTLIKE and it.kind != "scalar":
                self.error(e.args[1], f"array index must be an integer, got {describe(it)}")
            if bt.kind == "error":
                return ERROR, lv
            if bt.kind != "array":
                self.error(e, f"'{_show(e.args[0])}' of type {describe(bt)} is not an array")
                return ERROR, lv
            v = None if self.evaluation else self.const_value(e.args[1], scope)
            if isinstance(v, int) and bt.size is not None and not (0 <= v < bt.size):
                self.error(e.args[1], f"index {v} out of bounds for array of size {bt.size}")
            el = bt.elem
            return (el.with_(const=True) if bt.const and not el.const else el), lv
        if k == "member":
            if e.args[0].kind == "id":
                psym = scope.lookup(e.args[0].value)
                if psym is not None and psym.kind == "process":
                    return self.process_member(e, psym), True
            bt, lv = self.typed(e.args[0], scope)
            if bt.kind == "error":
                return ERROR, lv
            if bt.kind != "struct":
                self.error(e, f"member access '.{e.value}' on '{_show(e.args[0])}' of non-struct type "
                              f"{describe(bt)}")
                return ERROR, lv
            ft = bt.fields.get(e.value)
            if ft is None:
                self.error(e, f"{describe(bt.with_(const=False))} has no field '{e.value}'")
                return ERROR, lv
            return (ft.with_(const=True) if bt.const and not ft.const else ft), lv
        if k == "call":
            return self.call(e, scope), False
        if k == "unary":
            t = self.expr(e.args[0], scope)
            if t.kind == "error":
                return ERROR, False
            if e.op == "!":
                if t.kind not in INTLIKE and t.kind != "clock":
                    self.error(e, f"operand of '!' must be boolean, got {describe(t)}")
                    return ERROR, False
                return BOOL, False
            if e.op == "~":
                if t.kind not in INTLIKE:
                    self.error(e, f"operand of '~' must be an integer, got {describe(t)}")
                    return ERROR, False
                return INT, False
            if t.kind not in NUMERIC:
                self.error(e, f"operand of unary '{e.op}' must be numeric, got {describe(t)}")
                return ERROR, False
            return (INT if t.kind == "bool" else t.with_(const=False, name="", lo=None, hi=None)), False
        if k in ("prefix", "postfix"):
            t, lv = self.typed(e.args[0], scope)
            self.require_modifiable(e.args[0], t, lv, f"operand of '{e.op}'")
            if t.kind not in ("int", "double", "clock", "error"):
                self.error(e, f"operand of '{e.op}' must be numeric, got {describe(t)}")
                return ERROR, False
            return t.with_(const=False), k == "prefix"
        if k == "assign":
            return self.assign(e, scope), False
        if k == "binary":
            return self.binary(e, scope), False
        if k == "ternary":
            self.condition(e.args[0], scope, "condition of '?:'")
            a = self.expr(e.args[1], scope)
            b = self.expr(e.args[2], scope)
            if a.kind == "error" or b.kind == "error":
                return ERROR, False
            if a.kind in NUMERIC and b.kind in NUMERIC:
                if "double" in (a.kind, b.kind):
                    return DOUBLE, False
                if a.kind == b.kind and (a.kind != "int" or (a.lo, a.hi) == (b.lo, b.hi)):
                    return a.with_(const=False), False
                return (DOUBLE if "clock" in (a.kind, b.kind) else INT), False  # a clock's value is a double
            if not same_type(a, b):
                self.error(e, f"branches of '?:' have incompatible types {describe(a)} and {describe(b)}")
                return ERROR, False
            return a, False
        if k == "deriv":
            t, lv = self.typed(e.args[0], scope)
            if not self.allow_deriv:
                self.error(e, f"derivative '{_show(e.args[0])}'' is only allowed in invariants")
            if t.kind not in ("clock", "error"):
                self.error(e, f"derivative of '{_show(e.args[0])}' of non-clock type {describe(t)}")
            return RATE, False
        if k == "quant":
            name, ts, line, col = e.value
            inner = Scope(scope)
            self.bound_var(inner, name, ts, line, col, f"'{e.op}'")
            body = self.expr(e.args[0], inner)
            if e.op == "sum":
                if body.kind not in NUMERIC:
                    self.error(e.args[0], f"body of 'sum' must be numeric, got {describe(body)}")
                    return ERROR, False
                return (DOUBLE if body.kind == "double" else INT), False
            if body.kind not in INTLIKE and body.kind != "error":
                self.error(e.args[0], f"body of '{e.op}' must be boolean, got {describe(body)}")
            return BOOL, False
        self.error(e, f"unsupported expression '{k}'")
        return ERROR, False

    def process_member(self, e: Expr, psym: Symbol) -> Type:
        """``P.loc`` (true in the states where process P is at location loc) or ``P.x`` (P's variable or
        parameter x), in a query."""
        tmpl: CheckedTemplate = psym.value
        e.args[0].type = Type("process", name=psym.name)
        if e.value in tmpl.locations:
            return BOOL
        sym = tmpl.scope.symbols.get(e.value)
        if sym is not None and sym.kind == "var":
            return sym.type
        self.error(e, f"process '{psym.name}' has no location or variable '{e.value}'")
        return ERROR

    def require_modifiable(self, target: Expr, t: Type, lv: bool, what: str) -> bool:
        if t.kind == "error":
            return False
        if not lv:
            self.error(target, f"{what} is not assignable (not a variable)")
            return False
        if t.const:
            name = _root_name(target) or _show(target)
            self.error(target, f"assignment to constant '{name}'")
            return False
        return True

    def assign(self, e: Expr, scope: Scope) -> Type:
        lhs, rhs = e.args
        lt, lv = self.typed(lhs, scope)
        rt = self.expr(rhs, scope)
        ok = self.require_modifiable(lhs, lt, lv, "left side of assignment")
        if not ok or rt.kind == "error":
            return lt if lt.kind != "error" else ERROR
        if e.op != "=":
            op = e.op[:-1]
            if op in ("+", "-", "*", "/"):
                if lt.kind not in NUMERIC or rt.kind not in NUMERIC:
                    self.error(e, f"invalid operands to '{e.op}': {describe(lt)} and {describe(rt)}")
                elif lt.kind in INTLIKE and rt.kind not in INTLIKE:
                    self.error(e, f"cannot assign {describe(rt)} to '{_show(lhs)}' of type {describe(lt)}")
            elif lt.kind not in INTLIKE or rt.kind not in INTLIKE:
                self.error(e, f"operands of '{e.op}' must be integers, got {describe(lt)} and {describe(rt)}")
            return lt
        if lt.kind == "chan":
            self.error(e, f"cannot assign to channel '{_show(lhs)}'")
        elif not assignable(lt, rt):
            self.error(e, f"cannot assign {describe(rt)} to '{_show(lhs)}' of type {describe(lt)}")
        return lt

    def binary(self, e: Expr, scope: Scope) -> Type:
        a = self.expr(e.args[0], scope)
        b = self.expr(e.args[1], scope)
        if a.kind == "error" or b.kind == "error":
            return BOOL if e.op in ("==", "!=", "<", "<=", ">", ">=", "&&", "||", "imply") else ERROR
        op = e.op
        if op in ("&&", "||", "imply"):
            for side, t in ((e.args[0], a), (e.args[1], b)):
                if t.kind not in INTLIKE:
                    self.error(side, f"operand of '{op}' must be boolean, got {describe(t)}")
            return BOOL
        if op in ("==", "!="):
            if a.kind in NUMERIC and b.kind in NUMERIC:
                return BOOL
            if a.kind == b.kind and a.kind in ("scalar", "struct", "array") and same_type(a, b):
                return BOOL
            self.error(e, f"cannot compare {describe(a)} with {describe(b)} using '{op}'")
            return BOOL
        if op in ("<", "<=", ">", ">="):
            if a.kind in NUMERIC and b.kind in NUMERIC:
                return BOOL
            self.error(e, f"invalid operands to '{op}': {describe(a)} and {describe(b)}")
            return BOOL
        if op in ("%", "<<", ">>", "&", "|", "^"):
            if a.kind in INTLIKE and b.kind in INTLIKE:
                return BOOL if (a.kind == b.kind == "bool" and op in "&|^") else INT
            self.error(e, f"operands of '{op}' must be integers, got {describe(a)} and {describe(b)}")
            return ERROR
        # + - * /
        if a.kind not in NUMERIC or b.kind not in NUMERIC:
            self.error(e, f"invalid operands to '{op}': {describe(a)} and {describe(b)}")
            return ERROR
        kinds = {a.kind, b.kind}
        if "double" in kinds or "rate" in kinds:
            return DOUBLE
        if "clock" in kinds:
            return Type("clock")
        return INT

    def call(self, e: Expr, scope: Scope) -> Type:
        name = e.value
        sym = scope.lookup(name)
        args = e.args
        if sym is None and self.evaluation and name in ("min", "max") and len(args) == 2:
            kinds = [self.expr(a, scope).kind for a in args]
            if all(k in ("int", "bool", "double", "clock") for k in kinds):
                return INT if all(k in INTLIKE for k in kinds) else DOUBLE
            self.error(e, f"arguments of '{name}' must be numbers")
            return ERROR
        if sym is None:
            self.error(e, f"call of undeclared function '{name}'")
            for a in args:
                self.expr(a, scope)
            return ERROR
        if sym.kind == "builtin":
            if len(args) != len(sym.params):
                self.error(e, f"function '{name}' expects {len(sym.params)} argument"
                              f"{'s' if len(sym.params) != 1 else ''} but got {len(args)}")
            for i, a in enumerate(args):
                t = self.expr(a, scope)
                want = sym.params[i] if i < len(sym.params) else "num"
                if t.kind == "error":
                    continue
                if want == "int" and t.kind not in INTLIKE:
                    self.error(a, f"argument {i + 1} of '{name}' must be an integer, got {describe(t)}")
                elif want == "num" and t.kind not in ("int", "bool", "double", "clock"):
                    self.error(a, f"argument {i + 1} of '{name}' must be numeric, got {describe(t)}")
            return sym.ret
        if sym.kind != "func":
            self.error(e, f"'{name}' is not a function")
            for a in args:
                self.expr(a, scope)
            return ERROR
        self.check_args(e, f"function '{name}'", sym.params, args, scope)
        return sym.ret

    def check_args(self, node: Expr, what: str, params: list, args: list, scope: Scope) -> None:
        if len(args) != len(params):
            self.error(node, f"{what} expects {len(params)} argument{'s' if len(params) != 1 else ''} "
                             f"but got {len(args)}")
        for i, a in enumerate(args):
            t, lv = self.typed(a, scope)
            if i >= len(params) or t.kind == "error":
                continue
            pname, pt, ref = params[i]
            if pt.kind == "error":
                continue
            if ref:
                if not lv:
                    self.error(a, f"argument {i + 1} of {what} must be a variable (reference parameter "
                                  f"'{pname}')")
                elif t.const and not pt.const:
                    self.error(a, f"constant '{_root_name(a) or _show(a)}' passed to non-const reference "
                                  f"parameter '{pname}' of {what}")
                elif not same_type(pt, t) and not (pt.kind == t.kind == "clock"):
                    self.error(a, f"argument {i + 1} of {what} has type {describe(t)}, reference parameter "
                                  f"'{pname}' needs {describe(pt)}")
            elif not assignable(pt.with_(const=False), t):
                self.error(a, f"argument {i + 1} of {what} has type {describe(t)}, parameter '{pname}' "
                              f"needs {describe(pt)}")

    # -- templates ------------------------------------------------------------------------------
    def template_scope(self, t: Template, global_types: set, value_of=None) -> tuple:
        """(scope, [(name, Type, ref)], parameter trees, declaration trees) of template ``t``: its parameters
        and local declarations, typed.  ``value_of(parameter VarDecl, its Type)``, called as each parameter
        is declared, binds it to an instance's argument and gives the value of a constant value parameter
        (the types that depend on it get their ranges and sizes), or None."""
        tname = t.name or "?"
        self.type_names = set(global_types)
        scope = Scope(self.global_scope, tname)
        params = []
        self.where = f"template {tname}, parameter"
        try:
            pdecls = P.parse_parameters(t.parameter, self.type_names)
        except P.ParseError as e:
            self.syntax(e)
            pdecls = []
        for p in pdecls:
            sym = self.declare_var(p, scope, is_param=True)
            params.append((p.name, sym.type, p.ref))
            if value_of is not None:
                value = value_of(p, sym.type)
                if sym.type.const and not p.ref and sym.type.kind in ("int", "bool", "double"):
                    sym.value = value
        self.where = f"template {tname}, declaration"
        declarations = self.check_decl_text(t.declaration, scope)
        return scope, params, pdecls, declarations

    def check_template(self, t: Template, global_types: set, value_of=None) -> tuple[list, CheckedTemplate]:
        tname = t.name or "?"
        scope, params, pdecls, declarations = self.template_scope(t, global_types, value_of)
        labels = []

        self.where = f"template {tname}"
        ids: dict[str, object] = {}
        names: set = set()
        for loc in t.locations + t.branchpoints:
            if not loc.id:
                self.error(None, "location without id")
            elif loc.id in ids:
                self.error(None, f"duplicate location id '{loc.id}'")
            ids[loc.id] = loc
            if loc.name:
                if loc.name in names:
                    self.error(None, f"duplicate location name '{loc.name}'")
                names.add(loc.name)
                if not loc.name.replace("_", "a").isalnum() or loc.name[0].isdigit():
                    self.error(None, f"location name '{loc.name}' is not an identifier")
        if not t.locations:
            self.error(None, "template has no locations")
        if t.init is None:
            if t.locations:
                self.error(None, "template has no initial location (missing <init>)")
        elif t.init not in ids or ids[t.init].branchpoint:
            self.error(None, f"initial location '{t.init}' is not a location of the template")

        for loc in t.locations:
            label = f"location {loc.id}" + (f" ({loc.name})" if loc.name else "")
            if loc.urgent and loc.committed:
                self.where = f"template {tname}, {label}"
                self.error(None, "location is both urgent and committed")
            for lb in loc.labels:
                self.where = f"template {tname}, {label}, {lb.kind}"
                tree = self.check_label(lb.kind, lb.text, scope, on_location=True)
                if tree is not None:
                    labels.append((loc.id, lb.kind, tree))
        for tr in t.transitions:
            place = f"template {tname}, transition {tr.id}"
            self.where = place
            for end, ref in (("source", tr.source), ("target", tr.target)):
                if ref is None:
                    self.error(None, f"transition has no {end}")
                elif ref not in ids:
                    self.error(None, f"transition {end} '{ref}' is not a location of template {tname}")
            escope = Scope(scope, tr.id)
            kinds = [lb.kind for lb in tr.labels]
            ordered = sorted(tr.labels, key=lambda lb: 0 if lb.kind == "select" else 1)
            for kd in set(kinds):
                if kd != "comments" and kinds.count(kd) > 1:
                    self.where = place
                    self.error(None, f"transition has more than one {kd} label")
            for lb in ordered:
                self.where = f"{place}, {lb.kind}"
                tree = self.check_label(lb.kind, lb.text, escope, on_location=False)
                if tree is not None:
                    labels.append((tr.id, lb.kind, tree))
        locations = tuple(loc.name or loc.id for loc in t.locations)
        return params, CheckedTemplate(tname, tuple(pdecls), tuple(declarations), tuple(labels), locations,
                                       scope)

    def check_label(self, kind: str, text: str, scope: Scope, on_location: bool):
        """The label's typed syntax tree (None when it is empty, unknown or does not parse)."""
        tn = self.type_names
        if kind in ("comments", "testcode", "") or not text.strip():
            return None
        try:
            if kind == "invariant" and on_location:
                e = P.parse_expression(text, tn)
                self.allow_deriv = True
                try:
                    self.condition(e, scope, "invariant")
                finally:
                    self.allow_deriv = False
                return e
            if kind == "exponentialrate" and on_location:
                rates = P.parse_rate(text, tn)
                for e in rates:
                    self.numeric(e, scope, "exponential rate")
                return list(rates)
            if kind == "guard" and not on_location:
                e = P.parse_expression(text, tn)
                self.condition(e, scope, "guard")
                return e
            if kind == "synchronisation" and not on_location:
                sync = P.parse_sync(text, tn)
                ch = sync[0]
                t = self.expr(ch, scope)
                if t.kind not in ("chan", "error"):
                    self.error(ch, f"synchronisation on '{_show(ch)}' which is not a channel "
                                   f"(type {describe(t)})")
                return sync
            if kind == "assignment" and not on_location:
                updates = P.parse_expression_list(text, tn)
                for e in updates:
                    self.expr(e, scope)
                return updates
            if kind == "select" and not on_location:
                selects = P.parse_select(text, tn)
                for name, ts, line, col in selects:
                    if name in scope.symbols:
                        self.diags.append(Diagnostic("error", self.where, line, col,
                                                     f"duplicate select variable '{name}'"))
                    self.bound_var(scope, name, ts, line, col, "select")
                return selects
            if kind == "probability" and not on_location:
                e = P.parse_expression(text, tn)
                self.numeric(e, scope, "probability weight")
                return e
            self.warning(None, f"unknown label kind '{kind}' on a "
                               f"{'location' if on_location else 'transition'}")
        except P.ParseError as e:
            self.syntax(e)
        return None

    def numeric(self, e: Expr, scope: Scope, what: str) -> None:
        t = self.expr(e, scope)
        if t.kind not in ("int", "bool", "double", "error"):
            self.error(e, f"{what} must be numeric, got {describe(t)}")

    # -- system ------------------------------------------------------------------------------------
    def check_system(self, text: str, templates: dict) -> tuple[list, list]:
        """(the system declaration's trees, (process name, template name) of each process a query may name)."""
        scope = Scope(self.global_scope, "system")
        decls = self.check_decl_text(text, scope, system=True)
        if not text.strip():
            self.error(None, "model has no system declaration")
            return decls, []
        procs: dict[str, list] = {}
        origin: dict[str, str] = {}  # process name -> its template
        system_lines = []
        for d in decls:
            if isinstance(d, Instantiation):
                target = templates.get(d.template)
                params = None
                if target is not None:
                    params = target[1]
                elif d.template in procs:
                    params = procs[d.template]
                else:
                    self.error(d, f"unknown template '{d.template}' in instantiation of '{d.name}'")
                if d.name in procs or d.name in templates or scope.lookup(d.name) is not None:
                    self.error(d, f"process name '{d.name}' is already declared")
                pscope = Scope(scope)
                own = []
                for p in d.params:
                    s = self.declare_var(p, pscope, is_param=True)
                    own.append((p.name, s.type, p.ref))
                if params is not None:
                    self.check_args(Expr(d.line, d.col, "call"), f"template '{d.template}'", params,
                                    d.args, pscope)
                procs[d.name] = own
                origin.setdefault(d.name, origin.get(d.template, d.template))
            elif isinstance(d, SystemDecl):
                system_lines.append(d)
        if not system_lines:
            self.error(None, "system declaration has no 'system' line")
        if len(system_lines) > 1:
            self.error(system_lines[1], "more than one 'system' line")
        seen = set()
        processes = [(name, tm) for name, tm in origin.items() if tm in templates]
        processes += [(name, name) for sl in system_lines for name, _, _ in sl.names
                      if name in templates and name not in origin]
        for sl in system_lines:
            for name, line, col in sl.names:
                node = Expr(line, col, "id", value=name)
                if name in seen:
                    self.error(node, f"process '{name}' listed twice in system line")
                seen.add(name)
                if name in procs:
                    if procs[name]:
                        self.error(node, f"partially instantiated process '{name}' cannot be listed directly")
                    continue
                if name in templates:
                    bad = [p for p in templates[name][1] if p[2] or not p[1].bounded]
                    if bad:
                        self.error(node, f"template '{name}' has parameter '{bad[0][0]}' and must be "
                                         f"instantiated before use in the system line")
                    continue
                self.error(node, f"system line names unknown process or template '{name}'")
        return decls, processes
