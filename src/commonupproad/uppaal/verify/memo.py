"""Memoisation of the model's functions that depend on their arguments only.

A function qualifies when it (and everything it calls) reads and writes no variable of the state —
only its parameters, locals and constants.  Its result and what it leaves in its reference
parameters are then a function of the argument values, so a call with the same values returns the
stored result and writes the stored reference values back.  The paper's road test
(``check_inlane_laneNet``) is called by a guard (``canTurn``) and again by the update that follows for
the same vehicle rectangle; successors of different states often repeat it too.
"""
from __future__ import annotations

from ..lang.ast import Expr, Stmt, VarDecl
from ..evaluate.expressions import Scope
from .effects import INSPECTED, HiddenRead

LIMIT = 200_000  # stored results per function (the table is cleared when full)
CHECK = 512  # stored results between two checks whether a kernel's results are worth storing


def _freeze(v):
    if isinstance(v, list):
        return tuple(_freeze(x) for x in v)
    return v


def _thaw(v):
    if isinstance(v, tuple):
        return [_thaw(x) for x in v]
    return v


def _walk(node, out_ids: list, out_calls: list) -> None:
    if isinstance(node, Expr):
        if node.kind == "id":
            out_ids.append(node.value)
        elif node.kind == "call":
            out_calls.append(node.value)
        for a in node.args:
            _walk(a, out_ids, out_calls)
    elif isinstance(node, Stmt):
        for x in (node.expr, *node.body):
            if x is not None:
                _walk(x, out_ids, out_calls)
        if node.kind == "if" and node.extra is not None:
            _walk(node.extra, out_ids, out_calls)
        if node.kind == "for":
            for x in node.extra:
                if x is not None:
                    _walk(x, out_ids, out_calls)
    elif isinstance(node, VarDecl):
        if node.init is not None:
            _walk(node.init, out_ids, out_calls)
        for dim in node.dims:
            if getattr(dim, "expr", None) is not None:
                _walk(dim.expr, out_ids, out_calls)


def _local_names(node, out: set) -> None:
    if isinstance(node, Stmt):
        if node.kind == "decl":
            for d in (node.body or []):
                if isinstance(d, VarDecl):
                    out.add(d.name)
            if isinstance(node.extra, VarDecl):
                out.add(node.extra.name)
        if node.kind == "forrange" and node.extra:
            out.add(node.extra[0])
        for x in node.body:
            _local_names(x, out)
        if node.kind == "if" and node.extra is not None:
            _local_names(node.extra, out)
    elif isinstance(node, VarDecl):
        out.add(node.name)


def stateless(sym, memo: dict) -> bool:
    """Whether ``sym`` (a compiled function) touches no state variable, directly or through calls."""
    if sym.py in memo:
        return memo[sym.py]
    memo[sym.py] = False  # recursion: not memoised
    d, scope = sym.decl, sym.decl_scope
    if d is None or scope is None:
        return False
    ids, calls = [], []
    _walk(d.body, ids, calls)
    local = {p.name for p in d.params}
    _local_names(d.body, local)
    ok = True
    for name in ids:
        if name in local:
            continue
        s = scope.lookup(name)
        if s is None:
            continue  # a local the scan did not see: refuse to be clever
        if s.kind == "gvar" and not s.t.const:
            ok = False
            break
        if s.kind in ("sref", "boxed", "local", "inline"):
            ok = False
            break
    if ok:
        for name in calls:
            s = scope.lookup(name)
            if s is not None and s.kind == "func" and not stateless(s, memo):
                ok = False
                break
    memo[sym.py] = ok
    return ok


def _freeze_code(t, v: str, depth: int = 0) -> str:
    """Source freezing the value ``v`` of type ``t`` (nested lists -> nested tuples)."""
    if t is None:
        return f"_freeze({v})"
    if t.kind == "array":
        if t.elem.scalar:
            return f"tuple({v})"
        x = f"_x{depth}"
        return f"tuple([{_freeze_code(t.elem, x, depth + 1)} for {x} in {v}])"
    if t.kind == "struct":
        if all(ft.scalar for _, ft in t.fields):
            return f"tuple({v})"
        return "(" + "".join(_freeze_code(ft, f"{v}[{i}]", depth) + ", " for i, (_, ft) in enumerate(t.fields)) + ")"
    return v


def _thaw_code(t, v: str, depth: int = 0) -> str:
    """Source rebuilding fresh nested lists from the frozen ``v`` of type ``t``."""
    if t is None:
        return f"_thaw({v})"
    if t.kind == "array":
        if t.elem.scalar:
            return f"list({v})"
        x = f"_x{depth}"
        return f"[{_thaw_code(t.elem, x, depth + 1)} for {x} in {v}]"
    if t.kind == "struct":
        if all(ft.scalar for _, ft in t.fields):
            return f"list({v})"
        return "[" + ", ".join(_thaw_code(ft, f"{v}[{i}]", depth) for i, (_, ft) in enumerate(t.fields)) + "]"
    return v


def _wrapper(fn, params, where: dict | None = None, py: str = ""):
    """A memoising wrapper with the generated function's calling convention, generated for the
    parameter types: the key holds every argument's value (and the current value of every reference,
    which the function may read); a hit writes the stored reference values back.  A key holding a
    hidden leaf (:mod:`.effects`, while a move's effect is learned) is not looked up: the function runs,
    and only what its own code inspects counts.  A function that runs as a native kernel is called
    directly (``where[py] = fn``) once fewer than half of its calls have been hits, checked every
    :data:`CHECK` stored results: a kernel call costs about as much as a lookup and storing its result."""
    args, key, outs, back = [], [], [], []
    for k, (_, pt, ref) in enumerate(params):
        a = f"a{k}"
        if ref and pt.scalar:  # a scalar reference: (container, index)
            args += [a, f"{a}i"]
            key.append(f"{a}[{a}i]")
            back.append(f"    {a}[{a}i] = _outs[{len(outs)}]")
            outs.append(f"{a}[{a}i]")
        elif ref:  # an aggregate reference: the list itself
            args.append(a)
            key.append(_freeze_code(pt, a))
            back.append(f"    {a}[:] = {_thaw_code(pt, f'_outs[{len(outs)}]')}")
            outs.append(_freeze_code(pt, a))
        else:
            args.append(a)
            key.append(a if pt.scalar else _freeze_code(pt, a))
    sig = ", ".join(args)
    src = "\n".join([
        f"def _memo_call({sig}):",
        f"    _key = ({''.join(k + ', ' for k in key)})",
        "    try:",
        "        _hit = _table.get(_key)",
        "    except _HiddenRead:",  # a hidden leaf in the key: hashing it is no read, the function's code runs
        "        _INSPECTED.pop()",
        f"        return _fn({sig})",
        "    if _hit is None:",
        f"        _result = _fn({sig})",
        "        if len(_table) >= _LIMIT:",
        "            _table.clear()",
        "        elif len(_table) & _CHECK == _CHECK and _mode is not None and _mode[0] == 1 and \\",
        "                _hits[0] < len(_table):",
        "            _ns[_py] = _fn",  # a kernel: cheaper than a lookup that mostly misses
        "        _table[_key] = (_freeze(_result) if type(_result) is list else _result, "
        f"({''.join(o + ', ' for o in outs)}))",
        "        return _result",
        "    _hits[0] += 1",
        "    _result, _outs = _hit",
        *back,
        "    return _thaw(_result) if type(_result) is tuple else _result",
    ]) + "\n"
    table: dict = {}
    ns = {"_fn": fn, "_table": table, "_LIMIT": LIMIT, "_freeze": _freeze, "_thaw": _thaw,
          "_HiddenRead": HiddenRead, "_INSPECTED": INSPECTED, "_hits": [0], "_CHECK": CHECK - 1,
          "_mode": getattr(fn, "mode", None), "_ns": where if where is not None else {}, "_py": py}
    exec(compile(src, f"<uppaal memo {getattr(fn, '__name__', 'function')}>", "exec"), ns)
    call = ns["_memo_call"]
    call.__wrapped__ = fn
    call.table = table
    return call


def _entries(scopes: list[Scope]) -> tuple[dict, list]:
    """(every stateless function by python name, the ones worth wrapping): those that state-dependent
    code calls and that loop or call others (cheap ones are not worth a lookup; the callees of a
    wrapped function are reached through it)."""
    memo: dict = {}
    funcs = {}
    for scope in scopes:
        for name, s in scope.names.items():
            if s.kind == "func" and s.decl is not None:
                funcs.setdefault(s.py, (s, scope))
    wanted = {}
    for py, (s, scope) in funcs.items():
        if stateless(s, memo):
            continue
        ids, calls = [], []
        _walk(s.decl.body, ids, calls)
        for name in calls:
            c = scope.lookup(name)
            if c is not None and c.kind == "func" and c.decl is not None and stateless(c, memo):
                wanted[c.py] = c
    entries = []
    for py, c in wanted.items():
        ids, calls = [], []
        _walk(c.decl.body, ids, calls)
        if not _loops(c.decl.body) and len(calls) < 2:
            continue
        entries.append(py)
    pure = {py: s for py, (s, _) in funcs.items() if stateless(s, memo)}
    return pure, entries


def memoise(ns: dict, scopes: list[Scope]) -> list[str]:
    """Wrap the stateless functions that state-dependent code calls and that loop or call others.
    Returns the python names wrapped."""
    pure, entries = _entries(scopes)
    for py in entries:
        ns[py] = _wrapper(ns[py], pure[py].params, ns, py)
    return entries


def install_kernels(ns: dict, scopes: list[Scope], module, budget=None):
    """Replace the stateless functions :func:`memoise` would wrap by native kernels where they qualify
    (:mod:`commonupproad.uppaal.evaluate.native`; each falls back to its generated Python on any
    failed check).  ``budget``: CPU seconds of reference code before a kernel is used (see
    :func:`~commonupproad.uppaal.evaluate.native.compile_native`).  Returns what was built (None when
    no function qualifies)."""
    from ..evaluate.native import compile_native

    pure, entries = _entries(scopes)
    memo: dict = {}
    state = {}  # the functions that name state variables: kernels where they qualify (see compile_native)
    for scope in scopes:
        for s in scope.names.values():
            if s.kind == "func" and s.decl is not None and s.py not in pure and not stateless(s, memo):
                state.setdefault(s.py, s)
    if not entries and not state:
        return None
    built = compile_native(module, pure, entries, budget, state)
    for py, w in built.wrappers.items():
        ns[py] = w
    return built


def _loops(node) -> bool:
    if isinstance(node, Stmt):
        if node.kind in ("for", "forrange", "while", "do"):
            return True
        kids = list(node.body) + ([node.extra] if node.kind == "if" and node.extra is not None else [])
        return any(_loops(k) for k in kids if isinstance(k, Stmt))
    return False


def touched_globals(sym, seen: dict | None = None):
    """The python names of every non-constant global that ``sym`` (a compiled function: a guard,
    update or invariant) names, directly or in the functions it calls: a superset of what it reads
    and writes.  None when some name cannot be resolved (no claim is made)."""
    seen = {} if seen is None else seen  # python name -> result (shared by calls: every result is final)
    if sym.py in seen:
        r = seen[sym.py]
        return None if r is _BUSY else r  # recursion: no claim (a cached result would miss names)
    d, scope = sym.decl, sym.decl_scope
    if d is None or scope is None:
        return None
    seen[sym.py] = _BUSY
    seen[sym.py] = out = _touched(sym, d, scope, seen)
    return out


_BUSY = object()


def _touched(sym, d, scope, seen: dict):
    ids, calls = [], []
    _walk(d.body, ids, calls)
    local = {p.name for p in d.params}
    _local_names(d.body, local)
    out: set = set()
    for name in ids:
        s = scope.lookup(name)
        if s is not None and s.kind == "gvar":
            if not s.t.const:
                out.add(s.py)  # even where a local of the same name may shadow it: a superset
        elif name in local:
            continue
        elif s is None or s.kind not in ("const", "func", "type", "chan"):
            return None
    for name in calls:
        s = scope.lookup(name)
        if s is None:
            continue  # a built-in
        if s.kind != "func":
            return None
        inner = touched_globals(s, seen)
        if inner is None:
            return None
        out |= inner
    return frozenset(out)
