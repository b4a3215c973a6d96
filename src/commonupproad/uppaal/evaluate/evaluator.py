"""The public evaluator: a concrete valuation of an UPPAAL model's declarations plus calls into it.

>>> ev = Evaluator.from_model("model.xml")     # path or XML text; template=NAME adds its locals
>>> ev.set("x", 12); ev.get("x")
>>> ev.call("collide"), ev.call("step", 2), ev.eval("x + 2 * y > 3")
>>> s = ev.snapshot(); ...; ev.restore(s)
"""
from __future__ import annotations

import os
from typing import Any, Optional

from ..lang.ast import Expr, Instantiation, SystemDecl
from ..lang.checker import Checker
from ..lang.model import ModelXmlError, Template, read_model
from ..lang.parser import ParseError, parse_expression, parse_parameters
from .compiler import FunctionCompiler, ModuleCompiler, builtin_scope
from .expressions import Scope, Sym
from .runtime import EvaluationError, copy_value
from .values import from_python, to_python, vt_of


def _parse_error(e: ParseError, where: str) -> EvaluationError:
    err = EvaluationError(f"{where}: syntax error: {e.message}" if where else f"syntax error: {e.message}",
                          e.line, e.col)
    return err


def _first_error(diags: list, where: str) -> None:
    """Raise the checker's first error among ``diags`` (prefixed with ``where``), if any."""
    for d in diags:
        if d.severity == "error":
            raise EvaluationError(f"{where}: {d.message}" if where else d.message, d.line, d.column)


class Evaluator:
    """Global (and optionally one template's) declarations compiled into Python, with a valuation.

    Every text is typed by the language checker first (its first error is raised, at its line:col) and
    compiled from the typed trees."""

    def __init__(self, declarations: str = "", *, template_declarations: str = "", template_parameters: str = "",
                 params: Optional[dict] = None, template: str = "", system: str = "", optimise: bool = True,
                 checked=None):
        """``checked``: the global and system declarations are those of this
        :class:`~..lang.checker.CheckedModel` (typed already; the texts are then not used)."""
        self._args = (declarations, dict(template_declarations=template_declarations, system=system,
                                         optimise=optimise, template_parameters=template_parameters,
                                         params=params, template=template, checked=checked))
        self._module = ModuleCompiler(optimise=optimise)
        self._ns = self._module.ns
        self._global = Scope(builtin_scope())
        self._scope = self._global
        self._exprs: dict[str, tuple] = {}
        self._paths: dict = {}
        if checked is not None:
            self._checker = Checker([], checked.scope, checked.type_names, evaluation=True)
            decls = list(checked.declarations)
        else:
            self._checker = Checker([], evaluation=True)
            decls = self._check(lambda: self._checker.check_decl_text(declarations, self._checker.global_scope), "")
        self._cscope = self._checker.global_scope  # the checker's scope of self._scope
        self._module.declare(decls, self._global)
        self._instances: dict = {}
        if system or checked is not None:
            if checked is not None:
                sdecls = list(checked.system)
            else:
                sdecls = self._check(lambda: self._checker.check_decl_text(system, self._cscope, system=True),
                                     "system declarations")
            for d in sdecls:
                if isinstance(d, Instantiation):
                    self._instances[d.name] = d
            try:
                self._module.declare([d for d in sdecls if not isinstance(d, (Instantiation, SystemDecl))],
                                     self._global)
            except EvaluationError as e:
                raise EvaluationError(f"system declarations: {e.message}", e.line, e.col) from None
        if template:
            self._bind_template(template, template_parameters, template_declarations, params or {})

    @property
    def _type_names(self) -> set:
        return self._checker.type_names

    def _check(self, step, where: str):
        """``step()`` (a checker call) with the checker's first error raised."""
        diags = self._checker.diags = []
        out = step()
        _first_error(diags, where)
        return out

    def _typed(self, e: Expr, where: str, scope=None) -> Expr:
        """``e`` typed by the checker in ``scope`` (the checker's scope of the evaluator's by default)."""
        self._check(lambda: self._checker.expr(e, self._cscope if scope is None else scope), where)
        return e

    # ------------------------------------------------------------ construction
    @classmethod
    def from_declarations(cls, text: str, optimise: bool = True) -> "Evaluator":
        """Evaluate a declaration text (as an ``nta`` global declaration)."""
        return cls(text, optimise=optimise)

    @classmethod
    def from_model(cls, source, template: Optional[str] = None, params: Optional[dict] = None,
                   process: Optional[str] = None, optimise: bool = True) -> "Evaluator":
        """The global (and system-section) declarations of an UPPAAL XML model (a path or XML text).

        With ``template``, that template's parameters are bound from ``params`` (Python values or
        expression texts; a reference parameter takes the name of a global variable) and its local
        declarations are added. ``process`` does the same for an instantiation of the system section
        (``obs = MovingObs(13, initCS13, ...);``) with its own arguments. ``optimise=False`` compiles
        without inlining and loop rewriting (a reference for the optimised code).
        """
        try:
            model = read_model(source if not isinstance(source, os.PathLike) else os.fspath(source))
        except ModelXmlError as e:
            raise EvaluationError(e.message, e.line, e.col) from None
        except OSError as e:
            raise EvaluationError(f"cannot read the model: {e}") from None
        if process is not None:
            ev = cls(model.declaration, system=model.system, optimise=optimise)
            inst = ev._instances.get(process)
            if inst is None or inst.params:
                raise EvaluationError(f"no process '{process}' instantiated in the system declarations")
            template = inst.template
            tm = [t for t in model.templates if t.name == template]
            if not tm:
                raise EvaluationError(f"process '{process}': no template '{template}' in the model")
            plist = ev._parameters(template, tm[0].parameter)
            if len(plist) != len(inst.args):
                raise EvaluationError(f"process '{process}': {len(inst.args)} argument(s) for {len(plist)} "
                                      "parameter(s)", inst.line, inst.col)
            params = {p.name: a for p, a in zip(plist, inst.args)}
            return cls(model.declaration, system=model.system, template_declarations=tm[0].declaration,
                       template_parameters=tm[0].parameter, params=params, template=template, optimise=optimise)
        if template is None:
            return cls(model.declaration, system=model.system, optimise=optimise)
        for t in model.templates:
            if t.name == template:
                return cls(model.declaration, system=model.system, template_declarations=t.declaration,
                           template_parameters=t.parameter, params=params, template=template, optimise=optimise)
        raise EvaluationError(f"no template '{template}' in the model")

    def _parameters(self, name: str, parameters: str) -> list:
        try:
            return parse_parameters(parameters, self._type_names)
        except ParseError as e:
            raise _parse_error(e, f"template {name} parameters") from None

    def _argument(self, value, t, what: str):
        """A template argument: a Python value, an expression text or a parsed expression."""
        if isinstance(value, str):
            try:
                value = parse_expression(value, self._type_names)
            except ParseError as e:
                raise _parse_error(e, what) from None
        if not isinstance(value, Expr):
            return from_python(t.unconst(), value, what)
        if value.type is None:
            self._typed(value, what, self._checker.global_scope)
        fc = FunctionCompiler(self._module, None, const_only=False)
        code = fc.conv(fc.expr(value, self._global), t.unconst(), value)
        return self._module.run_expr(fc, code, what)

    def _bind_template(self, name: str, parameters: str, declarations: str, params: dict) -> None:
        scope = Scope(self._global)
        given = dict(params)
        diags: list = []
        self._checker.diags = diags

        def bind(p, ctype):
            """Bind the parameter ``p`` (typed ``ctype`` by the checker); the value of a constant."""
            _first_error(diags, f"template {name}")
            if p.name not in given:
                raise EvaluationError(f"template {name}: no value for the parameter '{p.name}'", p.line, p.col)
            value = given.pop(p.name)
            t = vt_of(ctype, p)
            if p.ref:
                if isinstance(value, Expr) and value.kind == "id":
                    value = value.value
                target = self._global.lookup(value) if isinstance(value, str) else None
                writable = target is not None and target.kind == "gvar" and not target.t.const
                if target is None or target.kind not in ("gvar", "const") or not (
                        t.shape_equal(target.t) if not t.const else t.compatible(target.t)) or not (
                        t.const or writable):
                    raise EvaluationError(f"template {name}: reference parameter '{p.name}' needs the name of "
                                          f"a {'' if t.const else 'non-constant '}global variable of type "
                                          f"{t.describe()}", p.line, p.col)
                scope.names[p.name] = target
                return None
            py = f"p_{name}_{p.name}"
            self._ns[py] = self._argument(value, t, f"template {name} parameter {p.name}")
            self._checker.diags = diags
            scope.names[p.name] = Sym("const" if t.const and t.scalar else "gvar", py, t, self._ns[py])
            return self._ns[py]

        tm = Template(name, parameter=parameters, declaration=declarations)
        cscope, _, _, decls = self._checker.template_scope(tm, self._checker.type_names, bind)
        _first_error(diags, f"template {name}")
        if given:
            raise EvaluationError(f"template {name} has no parameter(s) {', '.join(sorted(given))}")
        try:
            self._module.declare(decls, scope, prefix=f"t_{name}_")
        except EvaluationError as e:
            raise EvaluationError(f"template {name}: {e.message}", e.line, e.col) from None
        self._scope = scope
        self._cscope = cscope

    # --------------------------------------------------------------- valuation
    def _variable(self, path: str, writing: bool):
        """(type, container, key) of a variable path like ``a[2].pos.x``."""
        e = self._paths.get(path)
        if e is None:
            try:
                e = parse_expression(path, self._type_names)
            except ParseError as err:
                raise EvaluationError(f"bad variable path {path!r}: {err.message}") from None
            if e is None:
                raise EvaluationError("empty variable path")
            self._paths[path] = e
        return self._locate(e, path, writing)

    def _locate(self, e, path: str, writing: bool):
        if e.kind == "id":
            s = self._scope.lookup(e.value)
            if s is None or s.kind not in ("gvar", "const"):
                raise EvaluationError(f"no variable '{e.value}'")
            if writing and (s.kind == "const" or s.t.const):
                raise EvaluationError(f"'{e.value}' is a constant")
            return s.t, self._ns, s.py
        if e.kind in ("index", "member"):
            t, c, k = self._locate(e.args[0], path, writing)
            base = c[k]
            if e.kind == "index":
                idx = e.args[1]
                neg = idx.kind == "unary" and idx.op == "-" and idx.args[0].kind == "int"
                if t.kind != "array" or not (idx.kind == "int" or neg):
                    raise EvaluationError(f"bad variable path {path!r}: index a declared array by a number")
                i = -idx.args[0].value if neg else idx.value
                if not 0 <= i < t.size:
                    raise EvaluationError(f"{path}: index {i} out of range [0,{t.size - 1}]")
                return t.elem, base, i
            if t.kind != "struct" or t.field_index(e.value) < 0:
                raise EvaluationError(f"{path}: no field '{e.value}'")
            i = t.field_index(e.value)
            return t.fields[i][1], base, i
        raise EvaluationError(f"bad variable path {path!r}")

    def get(self, path: str) -> Any:
        """The value of a variable (path): int/bool/float, lists for arrays, dicts for structs."""
        t, c, k = self._variable(path, False)
        return to_python(t, c[k])

    def set(self, path: str, value: Any) -> None:
        """Assign a variable (path); ranges are checked."""
        t, c, k = self._variable(path, True)
        c[k] = from_python(t.unconst(), value, path)

    def variables(self) -> list[str]:
        """Names of the (global and template) variables, constants included."""
        out, s = [], self._scope
        while s is not None and s.parent is not None:
            out.extend(n for n, y in s.names.items() if y.kind in ("gvar", "const") and y.py)
            s = s.parent
        return out

    def functions(self) -> list[str]:
        out, s = [], self._scope
        while s is not None:
            out.extend(n for n, y in s.names.items() if y.kind == "func")
            s = s.parent
        return out

    def snapshot(self) -> dict:
        """A copy of all non-constant variables (for :meth:`restore`)."""
        out, s = {}, self._scope
        while s is not None:
            for y in s.names.values():
                if y.kind == "gvar" and not y.t.const and y.py not in out:
                    out[y.py] = copy_value(self._ns[y.py])
            s = s.parent
        return out

    def restore(self, snap: dict) -> None:
        for py, v in snap.items():
            self._ns[py] = copy_value(v)

    # ------------------------------------------------------------------ calls
    def _function(self, name: str) -> Sym:
        s = self._scope.lookup(name)
        if s is None or s.kind != "func":
            raise EvaluationError(f"no function '{name}'")
        return s

    def call(self, name: str, *args) -> Any:
        """Call a declared function with Python values or variable paths (strings; required for
        reference parameters that should write back)."""
        s = self._function(name)
        if len(args) != len(s.params):
            raise EvaluationError(f"'{name}' takes {len(s.params)} argument(s), got {len(args)}")
        py_args = []
        for a, (pname, pt, ref) in zip(args, s.params):
            if ref and isinstance(a, str):
                t, c, k = self._variable(a, not pt.const)
                if not pt.compatible(t) or t.kind != pt.kind:
                    raise EvaluationError(f"'{name}': parameter '{pname}' of type {pt.describe()} given {a}")
                py_args += [c, k] if pt.scalar else [c[k]]
            elif isinstance(a, str):  # a value parameter given a variable path: its value
                t, c, k = self._variable(a, False)
                py_args.append(from_python(pt.unconst(), to_python(t, c[k]), f"{name}({pname})"))
            elif ref and pt.scalar:
                py_args += [[from_python(pt.unconst(), a, f"{name}({pname})")], 0]
            else:
                py_args.append(from_python(pt.unconst(), a, f"{name}({pname})"))
        fn = self._ns[s.py]
        try:
            result = fn(*py_args)
        except RecursionError:
            raise EvaluationError(f"'{name}': recursion too deep") from None
        return None if s.t.kind == "void" else to_python(s.t, result)

    def function(self, name: str):
        """The compiled Python function itself (fast repeated calls with stored values as arguments)."""
        return self._ns[self._function(name).py]

    def eval(self, text: str) -> Any:
        """Evaluate an expression (side effects on the valuation are kept)."""
        entry = self._exprs.get(text)
        if entry is None:
            try:
                e = parse_expression(text, self._type_names)
            except ParseError as err:
                raise _parse_error(err, "") from None
            if e is None:
                raise EvaluationError("empty expression")
            self._typed(e, "")
            fc = FunctionCompiler(self._module, None, const_only=False)
            r = fc.expr(e, self._scope)
            code = fc.need(r, f"'{e.line}:{e.col}'")
            name = self._module.fresh("_expr")
            glob = f"    global {', '.join(sorted(fc.globals_written))}\n" if fc.globals_written else ""
            fn = self._module.run(f"def {name}():\n{glob}    return {code}\n", name)
            entry = self._exprs[text] = (fn, r.t)
        fn, t = entry
        try:
            return to_python(t, fn()) if t.kind != "void" else None
        except RecursionError:
            raise EvaluationError("recursion too deep") from None

    def copy(self) -> "Evaluator":
        """An independent evaluator over the same declarations with the current valuation (recompiles)."""
        twin = Evaluator(*self._args[:1], **self._args[1])
        twin.restore(self.snapshot())
        return twin
