"""Static analyses of function bodies used by the compiler's optimisations (all conservative)."""
from __future__ import annotations

from ..lang.ast import Expr, Stmt, VarDecl
from .runtime import BUILTINS


#: expression kinds an inlined function body may contain (pure, evaluated left to right)
_STRAIGHT = frozenset(["int", "double", "bool", "id", "unary", "binary", "index", "member", "call"])


def effects(e, scope) -> bool:
    """Whether evaluating ``e`` may write a variable (assignments, ++/--, user function calls)."""
    if e.kind in ("assign", "prefix", "postfix"):
        return True
    if e.kind == "call":
        s = scope.lookup(e.value)
        if s is not None and s.kind == "func" and s.inline is None:
            return True
    return any(effects(a, scope) for a in e.args if isinstance(a, Expr))


def inlinable_body(body, params: list, scope):
    """The return expression of ``{ return e; }`` when calls may be replaced by ``e`` itself."""
    if body.kind != "block" or len(body.body) != 1 or body.body[0].kind != "return" or body.body[0].expr is None:
        return None
    if any(ref or not pt.scalar for _, pt, ref in params):
        return None
    e = body.body[0].expr
    names = {n for n, _, _ in params}
    used: set = set()

    def ok(x) -> bool:
        if x.kind not in _STRAIGHT or (x.kind == "binary" and x.op in ("&&", "||", "imply")):
            return False
        if x.kind == "call":
            if x.value in names or x.value not in BUILTINS or scope.lookup(x.value) is not None:
                return False
        if x.kind == "id":
            used.add(x.value)
        return all(ok(a) for a in x.args)

    if not ok(e) or not names <= used:
        return None
    return e


def ids_passed_by_ref(node, scope, out: set) -> None:
    """Names given as arguments to scalar reference parameters anywhere below ``node``."""
    if isinstance(node, Expr):
        if node.kind == "call":
            s = scope.lookup(node.value)
            if s is not None and s.kind == "func":
                for a, (_, pt, ref) in zip(node.args, s.params):
                    if ref and pt.scalar and not pt.const and a.kind == "id":
                        out.add(a.value)
        for a in node.args:
            ids_passed_by_ref(a, scope, out)
    elif isinstance(node, Stmt):
        for x in (node.expr, *node.body):
            if x is not None:
                ids_passed_by_ref(x, scope, out)
        if node.kind == "if" and node.extra is not None:
            ids_passed_by_ref(node.extra, scope, out)
        if node.kind == "for":
            for x in node.extra:
                if x is not None:
                    ids_passed_by_ref(x, scope, out)
    elif isinstance(node, VarDecl) and node.init is not None:
        ids_passed_by_ref(node.init, scope, out)


def has_continue(s, kind: str = "continue") -> bool:
    """Whether a ``continue`` (or ``kind``) in ``s`` belongs to the loop around ``s`` (not an inner loop)."""
    if not isinstance(s, Stmt):
        return False
    if s.kind == kind:
        return True
    if s.kind in ("for", "forrange", "while", "do"):
        return False
    kids = list(s.body) + ([s.extra] if s.kind == "if" and s.extra is not None else [])
    return any(has_continue(k, kind) for k in kids)


#: counted loops with at most this many iterations (and no break/continue) are unrolled
UNROLL = 4


def is_increment(e, name: str) -> bool:
    """``i++``, ``++i``, ``i += 1`` or ``i = i + 1``."""
    if e is None:
        return False
    is_i = lambda x: x is not None and x.kind == "id" and x.value == name  # noqa: E731
    one = lambda x: x.kind == "int" and x.value == 1  # noqa: E731
    if e.kind in ("prefix", "postfix") and e.op == "++":
        return is_i(e.args[0])
    if e.kind == "assign" and is_i(e.args[0]):
        if e.op == "+=":
            return one(e.args[1])
        r = e.args[1]
        return e.op == "=" and r.kind == "binary" and r.op == "+" and (
            (is_i(r.args[0]) and one(r.args[1])) or (is_i(r.args[1]) and one(r.args[0])))
    return False


def writes(node, name: str) -> bool:
    """Whether ``node`` may assign the variable ``name`` (or redeclares it: conservative)."""
    if isinstance(node, Expr):
        if node.kind in ("assign", "prefix", "postfix"):
            target = node.args[0]
            while target.kind in ("index", "member"):
                target = target.args[0]
            if target.kind == "id" and target.value == name:
                return True
        return any(writes(a, name) for a in node.args if a is not None)
    if isinstance(node, Stmt):
        if node.kind == "forrange" and node.extra[0] == name:
            return True
        parts = [node.expr, *node.body]
        if node.kind == "if":
            parts.append(node.extra)
        if node.kind == "for":
            parts.extend(node.extra)
        return any(writes(p, name) for p in parts if p is not None)
    if isinstance(node, VarDecl):
        return node.name == name or (node.init is not None and writes(node.init, name))
    return False


def _calls(node, out: list) -> None:
    if isinstance(node, Expr):
        if node.kind == "call":
            out.append(node)
        for a in node.args:
            _calls(a, out)
    elif isinstance(node, Stmt):
        for x in (node.expr, *node.body):
            if x is not None:
                _calls(x, out)
        if node.kind == "if" and node.extra is not None:
            _calls(node.extra, out)
        if node.kind == "for":
            for x in node.extra:
                if x is not None:
                    _calls(x, out)
    elif isinstance(node, VarDecl) and node.init is not None:
        _calls(node.init, out)


def _root(e):
    while isinstance(e, Expr) and e.kind in ("index", "member"):
        e = e.args[0]
    return e.value if isinstance(e, Expr) and e.kind == "id" else None


def _returns_name(node, names: set) -> bool:
    if isinstance(node, Stmt):
        if node.kind == "return" and node.expr is not None and _root(node.expr) in names:
            return True
        kids = [*node.body] + ([node.extra] if node.kind == "if" and node.extra is not None else [])
        return any(_returns_name(k, names) for k in kids)
    return False


def read_only_parameters(d, params: list, scope, writes_globals: bool) -> tuple[bool, frozenset]:
    """(pure, aggregate value parameters that need no copy) of a compiled function ``d``.

    Pure: it writes no global, has no non-constant reference parameter and calls only pure user
    functions.  A value parameter of a pure function needs no copy when the body never writes it, never
    passes it to a non-constant reference parameter and never returns it (the caller's object stays
    unchanged during the call, because nothing the call runs can write it).
    """
    calls: list = []
    _calls(d.body, calls)
    pure = not writes_globals and not any(ref and not pt.const for _, pt, ref in params)
    for c in calls:
        s = scope.lookup(c.value)
        if s is not None and s.kind == "func" and not s.pure:
            pure = False
    if not pure:
        return False, frozenset()
    keep = set()
    for name, pt, ref in params:
        if ref or pt.scalar or writes(d.body, name):
            continue
        keep.add(name)
    for c in calls:
        s = scope.lookup(c.value)
        if s is None or s.kind != "func":
            continue
        for a, (_, pt, ref) in zip(c.args, s.params):
            if ref and not pt.const and _root(a) in keep:
                keep.discard(_root(a))
    if _returns_name(d.body, keep):
        keep = {n for n in keep if not _returns_name(d.body, {n})}
    return True, frozenset(keep)
