"""A network of UPPAAL timed automata over integer time: processes, edges and the successor relation.

The model is checked once by :mod:`commonupproad.uppaal.lang` (its first error refuses it); the typed
trees -- global and system declarations, and per process its template's declarations and labels, typed
again for the instance when a type in the template depends on the instance's arguments -- are compiled by
:mod:`commonupproad.uppaal.evaluate` into one Python namespace (one prefix per process), so every guard,
update and invariant runs as generated Python with UPPAAL's int ranges and C semantics.  Which labels
constrain clocks is read from the checker's types.

A state is one flat tuple: the location index of every process, then every non-constant variable
leaf in declaration order (ints, bools, doubles; clocks as ints).  ``hybrid clock`` leaves are not
part of the state: symbolic verification abstracts them away, as UPPAAL does.

Time is digitised: a delay lasts one time unit and adds 1 to every clock, capped at ``M + 1`` where
``M`` is the largest constant any clock is compared with (in the model or the queries).  This is
exact for closed automata (only ``<=``, ``>=``, ``==`` against integer constants), which is what
:func:`build_network` accepts; strict or diagonal clock constraints, clock rates and non-integer
clock bounds are refused with one line.
"""
from __future__ import annotations

import itertools
import math
import os
import re
from dataclasses import dataclass, field
from typing import Callable, Optional

from ..lang.ast import Expr, FuncDecl, Stmt, SystemDecl, TypeSpec, VarDecl
from ..lang.checker import Checker, CheckedModel, check_instance, locate_diagnostic, types_name_locals
from ..lang.model import ModelXmlError, read_model
from ..lang.types import BOOL as CHECKED_BOOL, DOUBLE as CHECKED_DOUBLE, INT as CHECKED_INT, VOID as CHECKED_VOID
from ..lang.types import Type
from ..evaluate.compiler import FunctionCompiler
from ..evaluate.evaluator import Evaluator
from ..evaluate.expressions import Scope, Sym, declared
from ..evaluate.runtime import EvaluationError
from ..evaluate.values import VT, vt_of
from ...errors import InputError
from .effects import MISS, GuardEffects, Hidden, MoveEffects, visible_float

CMP = ("<", "<=", ">", ">=", "==", "!=")


class UnsupportedModel(InputError):
    """The model uses a construct the verifier does not treat (one line, with the XML position)."""


class VerificationAborted(InputError):
    """An expression could not be evaluated during exploration (UPPAAL aborts the verification too)."""


@dataclass
class Location:
    name: str
    id: str
    urgent: bool = False
    committed: bool = False
    invariant: Optional[Callable] = None  # () -> bool over the namespace
    rates: dict = field(default_factory=dict)  # hybrid clock key -> (expr, compile context) of x' == e


@dataclass
class Edge:
    process: int
    source: int
    target: int
    selects: tuple  # ((name, lo, hi), ...)
    guard: Optional[Callable]  # (*select values) -> bool
    channel: Optional[str]  # python name of the channel variable
    chan_index: Optional[Callable]  # (*select values) -> flat index into a channel array
    send: bool
    update: Optional[Callable]  # (*select values) -> None
    controllable: bool
    id: str = ""

    @property
    def combos(self):
        if not self.selects:
            return ((),)
        return itertools.product(*[range(lo, hi + 1) for _, lo, hi in self.selects])


@dataclass
class Process:
    name: str
    template: str
    locations: list
    init: int
    edges: list  # per source location: list[Edge]
    scope: Scope = None
    #: the template's trees as the checker typed them for this process (lang.checker.CheckedTemplate)
    typed: object = None

    def location_index(self, name: str) -> int:
        for i, loc in enumerate(self.locations):
            if loc.name == name:
                return i
        return -1


@dataclass
class Channel:
    py: str
    broadcast: bool
    urgent: bool
    size: int = 1  # flat size of a channel array


@dataclass
class Leaf:
    """One scalar of the state vector: ``code`` reads it from the namespace."""

    code: str
    kind: str  # int bool double clock hybrid
    name: str  # readable path, e.g. dStateEgo.position.x or Decisions.timer


class Network:
    """The compiled network.  ``successors(state)`` yields ``(next state, controllable, label)``;
    the label ``None`` stands for a delay of one time unit."""

    def __init__(self):
        self.processes: list[Process] = []
        self.channels: dict[str, Channel] = {}
        self.leaves: list[Leaf] = []
        self.var_index: dict[str, int] = {}  # python name of a state variable -> its first leaf
        self.var_types: dict[str, VT] = {}
        self.clock_bound = 0  # M: the largest constant clocks are compared with
        self.ns: dict = {}
        self.global_scope: Scope = None
        self.evaluator: Evaluator = None
        self.initial: tuple = ()
        self.model = None
        self.path = ""
        self._pack = self._unpack = self._delay = None
        self.has_clocks = False
        self.builder = None
        self.kernels = None  # evaluate.native.NativeFunctions, or None
        self.native: list = []  # python names of the functions that may run as kernels
        self.memoised: list = []
        self.checked: Optional[CheckedModel] = None  # the model's trees as the checker typed them
        self.cost = None  # (python name of a hybrid clock, rate functions per (process, location)) or None
        #: whether successors carry the cost clock's changes (the verifier explores without them and works
        #: them out when a minE/maxE query needs them: see Network.cost_changes_of)
        self.with_cost = True
        self._plans: dict = {}  # location vector -> _Plan (False: the reference enumeration)
        self._var_fns: dict = {}  # state variable -> (load it from a state, read its leaves, first slot, end)
        self._probe_fns: dict = {}  # state variable -> the same two where leaves may be hidden (.effects)
        self._var_src: dict = {}  # state variable -> (its line of _vunpack, the sources reading its leaves)
        self._clock_vars: frozenset = frozenset()  # the state variables with clock leaves (a delay changes them)
        self._touched: dict = {}  # label function -> frozenset of state variables it may touch, or None
        self._touched_funcs: dict = {}  # python name of a function -> the globals it names (or None)
        self._partial: dict = {}  # ("load" / "read", variables) -> generated function

    # ------------------------------------------------------------------ layout
    @property
    def nproc(self) -> int:
        return len(self.processes)

    def compile_layout(self, variables: list) -> None:
        """``variables``: [(py name, VT, readable name)] in declaration order."""
        pack, unpack, clocks, names, spans = [], [], [], [], []
        for py, t, readable in variables:
            self.var_index[py] = self.nproc + len(pack)
            self.var_types[py] = t
            names.append(py)
            unpack.append(f"    {py} = {self._rebuild(t, py, readable, pack, clocks)}")
            spans.append((py, self.var_index[py], self.nproc + len(pack)))
        self.has_clocks = bool(clocks)
        self._clocks, self._names = clocks, names
        glob = [f"    global {', '.join(names)}"] if names else []
        src = ["def _vpack():", "    return (" + "".join(f"{p}, " for p in pack) + ")",
               "def _vunpack(_S):"] + glob + (unpack or ["    pass"])
        for k, (py, a, b) in enumerate(spans):  # per variable: load it from a state, read its leaves
            src += [f"def _vload{k}(_S):", f"    global {py}", unpack[k],
                    f"def _vread{k}():", "    return (" + "".join(f"{pack[i - self.nproc]}, " for i in range(a, b)) + ")"]
            # the same where leaves may be hidden (learning a move's effect: see .effects)
            src += [f"def _vpload{k}(_S):", f"    global {py}", unpack[k].replace("float(", "_vfloat("),
                    f"def _vpread{k}():", "    return (" + "".join(
                        f"{pack[i - self.nproc].replace('_clk(', '_vclk(')}, " for i in range(a, b)) + ")"]
        offset = self.nproc
        text = re.sub(r"@(\d+)@", lambda m: f"_S[{int(m.group(1)) + offset}]", "\n".join(src) + "\n")
        self.ns["_vfloat"], self.ns["_vclk"] = visible_float, _visible_clk
        exec(compile(text, "<uppaal network layout>", "exec"), self.ns)
        self._pack, self._unpack = self.ns["_vpack"], self.ns["_vunpack"]
        self._var_fns = {py: (self.ns[f"_vload{k}"], self.ns[f"_vread{k}"], a, b) for k, (py, a, b) in enumerate(spans)}
        self._probe_fns = {py: (self.ns[f"_vpload{k}"], self.ns[f"_vpread{k}"]) for k, (py, _, _) in enumerate(spans)}
        self._clock_vars = frozenset(py for py, t, _ in variables if _has_clock(t))
        self._var_src = {py: (re.sub(r"@(\d+)@", lambda m: f"_S[{int(m.group(1)) + offset}]", unpack[k]),
                              [pack[i - self.nproc] for i in range(a, b)]) for k, (py, a, b) in enumerate(spans)}
        self.set_clock_bound(self.clock_bound)

    def set_clock_bound(self, bound: int) -> None:
        """Clocks count up to ``bound + 1`` (every value above the largest constant is alike)."""
        self.clock_bound = int(bound)
        ceiling = float(self.clock_bound + 1)
        glob = [f"    global {', '.join(self._names)}"] if self._names else []
        delay = [f"    {c} = {c} + 1.0 if {c} < {ceiling!r} else {ceiling!r}" for c in self._clocks]
        text = "\n".join(["def _vdelay():"] + glob + (delay or ["    pass"])) + "\n"
        exec(compile(text, "<uppaal network delay>", "exec"), self.ns)
        self._delay = self.ns["_vdelay"]
        self._plans.clear()  # the delay's learned effects depend on the ceiling

    def _rebuild(self, t: VT, code: str, readable: str, pack: list, clocks: list) -> str:
        """Python source rebuilding the value at ``code`` from slots ``@k]`` (numbered later)."""
        if t.kind == "array":
            return "[" + ", ".join(self._rebuild(t.elem, f"{code}[{i}]", f"{readable}[{i}]", pack, clocks)
                                   for i in range(t.size)) + "]"
        if t.kind == "struct":
            return "[" + ", ".join(self._rebuild(ft, f"{code}[{i}]", f"{readable}.{n}", pack, clocks)
                                   for i, (n, ft) in enumerate(t.fields)) + "]"
        if t.kind == "clock" and t.hybrid:
            return "_HNAN"
        if t.kind == "clock":
            self.leaves.append(Leaf(code, "clock", readable))
            pack.append(f"_clk({code})")
            clocks.append(code)
            return f"float(@{len(pack) - 1}@)"
        self.leaves.append(Leaf(code, t.kind, readable))
        pack.append(code)
        return f"@{len(pack) - 1}@"

    def pack(self, locs) -> tuple:
        return tuple(locs) + self._pack()

    def load(self, state: tuple) -> None:
        """Write ``state`` into the namespace (fresh lists: updates may change them in place)."""
        self._unpack(state)

    def touched(self, fn) -> Optional[frozenset]:
        """The state variables a guard, update or invariant may read or write (every non-constant
        global its code and its callees name); None when that cannot be said (then the whole state
        is loaded and read around it).  Worked out for every label while the network is built."""
        if fn not in self._touched:
            from .memo import touched_globals

            sym = getattr(fn, "label_sym", None)
            names = touched_globals(sym, self._touched_funcs) if sym is not None else None
            if names is not None and not all(py in self._var_fns for py in names):
                names = None
            self._touched[fn] = None if names is None else frozenset(names)
        return self._touched[fn]

    def partial_load(self, names: frozenset, compiled: bool = False):
        """A function writing the variables ``names`` of a state into the namespace (fresh lists),
        the others left as they are; None for no variable.  ``compiled``: one generated function
        (compiling costs more than a few hundred calls of the composed one save)."""
        if not names:
            return None
        key = ("load", names, compiled)
        fn = self._partial.get(key)
        if fn is None:
            order = sorted(names, key=lambda py: self._var_fns[py][2])
            loaders = tuple(self._var_fns[py][0] for py in order)
            if compiled and len(loaders) > 1:
                fn = self._exec("\n".join(["def _vload(_S):", f"    global {', '.join(order)}"]
                                          + [self._var_src[py][0] for py in order]) + "\n", "_vload")
            elif len(loaders) == 1:
                fn = loaders[0]
            else:
                def fn(state, _loaders=loaders):
                    for f in _loaders:
                        f(state)
            self._partial[key] = fn
        return fn

    def partial_read(self, names: frozenset, compiled: bool = False):
        """A function of a state returning its leaves with those of the variables ``names`` read from
        the namespace (what ``_vpack`` would give when only they may differ from the state);
        ``compiled`` as for :meth:`partial_load`."""
        key = ("read", names, compiled)
        fn = self._partial.get(key)
        if fn is None:
            n = self.nproc
            spans = sorted(self._var_fns[py][2:] + (self._var_fns[py][1],) for py in names
                           if self._var_fns[py][2] < self._var_fns[py][3])  # hybrid clocks: no leaves
            by_start = {self._var_fns[py][2]: py for py in names if self._var_fns[py][2] < self._var_fns[py][3]}
            if compiled and len(spans) > 1:
                pieces, prev = [], n
                for a, b, _ in spans:
                    if a > prev:
                        pieces.append(f"_S[{prev}:{a}]")
                    pieces.append("(" + "".join(f"{x}, " for x in self._var_src[by_start[a]][1]) + ")")
                    prev = b
                pieces.append(f"_S[{prev}:]")
                fn = self._exec(f"def _vread(_S):\n    return {' + '.join(pieces)}\n", "_vread")
            elif not spans:
                def fn(state, _n=n):
                    return state[_n:]
            elif len(spans) == 1:
                (a, b, r), = spans

                def fn(state, _n=n, _a=a, _b=b, _r=r):
                    return state[_n:_a] + _r() + state[_b:]
            else:
                spans = tuple(spans)

                def fn(state, _n=n, _spans=spans):
                    out, prev = (), _n
                    for a, b, r in _spans:
                        out += state[prev:a] + r()
                        prev = b
                    return out + state[prev:]
            self._partial[key] = fn
        return fn

    def effects(self, names: Optional[frozenset], locs: tuple, run, kind=MoveEffects) -> Optional["MoveEffects"]:
        """The learned effects (:mod:`.effects`) of a move to the locations ``locs`` that may touch the
        variables ``names`` and whose code ``run()`` runs its updates and says whether the target's
        invariants hold; None when what it touches cannot be said."""
        if names is None:
            return None
        order = sorted(names, key=lambda py: self._var_fns[py][2])
        leaves = tuple(p for py in order for p in range(self._var_fns[py][2], self._var_fns[py][3]))

        def probes(_fns=tuple(self._probe_fns[py] for py in order)):
            loads = tuple(f for f, _ in _fns)
            reads = tuple(f for _, f in _fns)

            def load(probe):
                for f in loads:
                    f(probe)

            def read():
                out = ()
                for f in reads:
                    out += f()
                return out
            return load, read
        variable = {}
        for py in order:
            a, b = self._var_fns[py][2], self._var_fns[py][3]
            for p in range(a, b):
                variable[p] = tuple(range(a, b))
        return kind(leaves, tuple(locs), probes, run, self._unpack, variable)

    def _read_all(self, state: tuple) -> tuple:
        """Every leaf read from the namespace (a partial read's signature)."""
        return self._pack()

    def _exec(self, text: str, name: str):
        code: dict = {}
        exec(compile(text, "<uppaal network layout>", "exec"), self.ns, code)
        return code[name]

    # ------------------------------------------------------------- successors
    def invariants_hold(self, locs) -> bool:
        for p, li in zip(self.processes, locs):
            inv = p.locations[li].invariant
            if inv is not None and not inv():
                return False
        return True

    def successors(self, state: tuple):
        """List of ``(next state, controllable, label, cost change)``; label ``None`` is the delay by one
        unit.  The edges of a location vector are sorted once into a :class:`_Plan` (its moves per set
        of failed guards, their targets, updates, invariants and controllability, and what each may
        touch); the result equals :meth:`successors_reference`, which enumerates the edges afresh for
        every state."""
        locs = state[:len(self.processes)]
        plan = self._plans.get(locs)
        if plan is None:
            plan = self._plans[locs] = _Plan.make(self, locs)
        if plan is False:
            return self.successors_reference(state)
        return plan.successors(self, state)

    def successors_reference(self, state: tuple):
        """The successors by enumerating every edge of the current locations (the reference)."""
        n = self.nproc
        locs = state[:n]
        self._unpack(state)
        committed = False
        urgent = False
        for p, li in zip(self.processes, locs):
            loc = p.locations[li]
            committed |= loc.committed
            urgent |= loc.urgent
        internal, sends, recvs = [], {}, {}
        for pi, (p, li) in enumerate(zip(self.processes, locs)):
            for e in p.edges[li]:
                for sel in e.combos:
                    try:
                        if e.guard is not None and not e.guard(*sel):
                            continue
                        key = None if e.channel is None else (
                            e.channel, e.chan_index(*sel) if e.chan_index is not None else 0)
                    except EvaluationError as err:
                        raise self._abort(err, p, e, "guard") from None
                    if key is None:
                        internal.append(((pi, e, sel),))
                    else:
                        (sends if e.send else recvs).setdefault(key, []).append((pi, e, sel))
        moves, urgent_sync = synchronised_moves(self.channels, internal, sends, recvs)
        out = []
        procs = self.processes
        cost = self.cost if self.with_cost else None
        ns = self.ns
        for move in moves:
            if committed and not any(procs[pi].locations[locs[pi]].committed for pi, _, _ in move):
                continue
            self._unpack(state)
            if cost is not None:
                ns[cost[0]] = _PROBE
            new = list(locs)
            for pi, e, sel in move:
                if e.update is not None:
                    try:
                        e.update(*sel)
                    except EvaluationError as err:
                        raise self._abort(err, procs[pi], e, "update") from None
                new[pi] = e.target
            try:
                if not self.invariants_hold(new):
                    continue
                nxt = tuple(new) + self._pack()
            except EvaluationError as err:
                raise self._abort(err, procs[move[0][0]], move[0][1], "invariant") from None
            out.append((nxt, any(e.controllable for _, e, _ in move), move,
                        None if cost is None else _probed(ns[cost[0]])))
        if not committed and not urgent and not urgent_sync:
            self._unpack(state)
            rate = None if cost is None else cost_rate(self.path, cost, locs)
            self._delay()
            try:
                if self.invariants_hold(locs):
                    out.append((tuple(locs) + self._pack(), True, None, None if rate is None else ("d", rate)))
            except EvaluationError as err:
                raise VerificationAborted(f"{self.path}: invariant after a delay: {err}") from None
        return out

    def cost_changes_of(self, states: list, succ: list, ticker=None, raw: Optional[list] = None) -> list:
        """The cost clock's change along every successor of an explored graph (``states``, ``succ``:
        the positions and controllability of each state's successors, explored without them; ``raw``:
        the successor lists the exploration got, else they are asked for again), in the order of
        ``succ``: the delay's rate in the state's locations; for a move, ``('+', 0.0)`` when no update of
        it may touch the clock, else what its updates do to it (run on the state, as :meth:`successors`
        does with the clock followed)."""
        index = {s: i for i, s in enumerate(states)} if raw is None else None
        cost_py, _ = self.cost
        ns = self.ns
        n = len(self.processes)
        loads: dict = {}  # location vector -> a load of what its rate functions may read (None: all)
        was, self.with_cost = self.with_cost, False
        try:
            out = []
            for i, s in enumerate(states):
                if ticker is not None:
                    ticker.tick()
                if raw is not None:
                    r = raw[i]
                else:
                    r = self.successors(s)
                    if [index.get(x) for x, _, _, _ in r] != [j for j, _ in succ[i]]:
                        raise VerificationAborted(f"{self.path}: the successors of a state changed when the "
                                                  "cost clock was followed (internal error)")
                row = []
                for _, _, move, _ in r:
                    if move is None:
                        locs = s[:n]
                        load = loads.get(locs, MISS)
                        if load is MISS:
                            fns = [f for f in (self.cost[1].get((pi, li)) for pi, li in enumerate(locs))
                                   if f is not None]
                            t = _union(self, fns)
                            load = loads[locs] = self._unpack if t is None else self.partial_load(t)
                        if load is not None:
                            load(s)
                        row.append(("d", cost_rate(self.path, self.cost, locs)))
                        continue
                    ups = [e.update for _, e, _ in move if e.update is not None]
                    if all((t := self.touched(u)) is not None and cost_py not in t for u in ups):
                        row.append(("+", 0.0))
                        continue
                    self._unpack(s)
                    ns[cost_py] = _PROBE
                    for pi, e, sel in move:
                        if e.update is not None:
                            try:
                                e.update(*sel)
                            except EvaluationError as err:
                                raise self._abort(err, self.processes[pi], e, "update") from None
                    row.append(_probed(ns[cost_py]))
                out.append(row)
            return out
        finally:
            self.with_cost = was

    def _abort(self, err: EvaluationError, p: Process, e: Edge, what: str) -> VerificationAborted:
        return VerificationAborted(f"{self.path}: process {p.name}, edge {e.id} ({what}): {err} "
                                   "(UPPAAL aborts the verification on an invalid evaluation)")

    # ------------------------------------------------------------- describing
    def describe_move(self, move) -> str:
        if move is None:
            return "delay 1"
        parts = []
        for pi, e, sel in move:
            p = self.processes[pi]
            s = f"{p.name}.{p.locations[e.source].name}->{p.locations[e.target].name}"
            if sel:
                s += "{" + ",".join(f"{n}={v}" for (n, _, _), v in zip(e.selects, sel)) + "}"
            parts.append(s)
        return " + ".join(parts)

    def describe_state(self, state: tuple) -> str:
        locs = ", ".join(f"{p.name}.{p.locations[li].name}" for p, li in zip(self.processes, state))
        vals = " ".join(f"{lf.name}={v}" for lf, v in zip(self.leaves, state[self.nproc:]))
        return f"({locs}) {vals}"


class _Plan:
    """The moves of one location vector, sorted once.

    ``entries`` lists every (edge, select value) of the current locations in the reference's order
    (process, then edge, then select value); their guards are evaluated per state in that order, so
    that an evaluation error is raised where the reference raises it.  A move is a tuple of enabled
    ``(process, edge, select)`` entries; its target locations, the invariants to check there, its
    updates, whether the controller owns it and whether the committed-location rule drops it depend
    on the location vector and the set of enabled entries only, and are kept per such set.

    Model code sees only what it names: before the guards, each move and the delay, only the
    variables that code may read or write are loaded from the state (see :meth:`Network.touched`;
    the values the namespace holds in other variables are never read by it), and a successor reads
    back only those variables: its other leaves are the state's.  Where that cannot be said, the
    whole state is loaded and read.
    """

    __slots__ = ("locs", "committed", "urgent", "delay_invariants", "entries", "cache", "delay_ok",
                 "guard_touched", "guard_load", "delay_touched", "calls", "compiled", "guarded", "bits", "learned",
                 "guard_learned")

    #: states after which a location vector's partial loads and reads are compiled into one function each
    COMPILE_AFTER = 200

    @staticmethod
    def make(net: "Network", locs: tuple):
        committed = urgent = False
        entries = []  # (process, edge, sel, guard or None, channel or None, send)
        for pi, li in enumerate(locs):
            loc = net.processes[pi].locations[li]
            committed |= loc.committed
            urgent |= loc.urgent
            for e in net.processes[pi].edges[li]:
                if e.chan_index is not None:
                    return False  # channel arrays: the key depends on the state
                for sel in e.combos:
                    entries.append((pi, e, sel, e.guard, e.channel, e.send))
        plan = _Plan()
        plan.locs = locs
        plan.committed = committed
        plan.urgent = urgent
        plan.entries = entries
        plan.guarded = tuple((1 << j, pi, e, sel, g) for j, (pi, e, sel, g) in enumerate(
            (pi, e, sel, g) for pi, e, sel, g, _, _ in entries if g is not None))
        plan.bits = {}  # entry index -> its bit in the set of failed guards
        j = 0
        for k, (_, _, _, g, _, _) in enumerate(entries):
            if g is not None:
                plan.bits[k] = 1 << j
                j += 1
        plan.cache = {}
        plan.learned = {}  # (failed guards, move position or None for the delay) -> MoveEffects or None
        plan.delay_invariants = [inv for inv in (net.processes[pi].locations[li].invariant
                                                 for pi, li in enumerate(locs)) if inv is not None]
        plan.delay_ok = not committed and not urgent
        plan.guard_touched = _union(net, [e.guard for _, e, _, g, _, _ in entries if g is not None])
        plan.delay_touched = _union(net, plan.delay_invariants)
        if plan.delay_touched is not None:
            plan.delay_touched |= net._clock_vars  # the delay adds 1 to every clock
        plan.calls = 0
        plan.compiled = False
        plan.guard_load = net._unpack if plan.guard_touched is None else net.partial_load(plan.guard_touched)
        plan.guard_learned = None if not plan.guarded else net.effects(
            plan.guard_touched, locs, _guard_runner(plan.guarded), GuardEffects)
        return plan

    def compile(self, net: "Network") -> None:
        """The moves kept so far again, with compiled partial loads and reads."""
        self.compiled = True
        if self.guard_touched is not None:
            self.guard_load = net.partial_load(self.guard_touched, True)
        for key in list(self.cache):
            self.cache[key] = self.moves(net, key)

    def moves(self, net: "Network", failed: int) -> tuple:
        """(moves, urgent synchronisation, how to load and read around the delay) when the guards
        of the entries with the bits ``failed`` are false, as the reference builds them, each move
        with its precomputed facts."""
        internal, sends, recvs = [], {}, {}
        for k in range(len(self.entries)):
            if self.bits.get(k, 0) & failed:
                continue
            pi, e, sel, _, channel, send = self.entries[k]
            if channel is None:
                internal.append(((pi, e, sel),))
            else:
                (sends if send else recvs).setdefault((channel, 0), []).append((pi, e, sel))
        moves, urgent_sync = synchronised_moves(net.channels, internal, sends, recvs)
        procs = net.processes
        locs = self.locs
        out = []
        for move in moves:
            if self.committed and not any(procs[pi].locations[locs[pi]].committed for pi, _, _ in move):
                continue
            new = list(locs)
            updates = []
            for pi, e, sel in move:
                if e.update is not None:
                    updates.append((e.update, sel, pi, e))
                new[pi] = e.target
            invs = [inv for inv in (procs[pi].locations[li].invariant for pi, li in enumerate(new))
                    if inv is not None]
            touched = _union(net, [u for u, _, _, _ in updates] + invs)
            load = net._unpack if touched is None else net.partial_load(touched, self.compiled)
            read = net._read_all if touched is None else net.partial_read(touched, self.compiled)
            learned = self.learned.get((failed, len(out)))
            if learned is None:
                learned = self.learned[(failed, len(out))] = net.effects(touched, new, _runner(updates, invs))
            out.append((move, tuple(new), tuple(updates), tuple(invs), any(e.controllable for _, e, _ in move),
                        load, read, learned))
        t = self.delay_touched
        delay = (net._unpack, net._read_all) if t is None else (
            net.partial_load(t, self.compiled), net.partial_read(t, self.compiled))
        learned = self.learned.get((failed, None))
        if learned is None and self.delay_ok and not urgent_sync:
            learned = self.learned[(failed, None)] = net.effects(t, self.locs, _delay_runner(net, self.delay_invariants))
        return tuple(out), urgent_sync, delay + (learned,)

    def successors(self, net: "Network", state: tuple) -> list:
        self.calls += 1
        if self.calls == self.COMPILE_AFTER:
            self.compile(net)
        cost = net.cost if net.with_cost else None
        failed = 0
        learned = self.guard_learned
        if cost is None and learned is not None and learned.on and (failed := learned.effect(state)) is not MISS:
            pass
        elif self.guarded:
            failed = 0
            if cost is not None:
                net._unpack(state)
            elif self.guard_load is not None:
                self.guard_load(state)
            for bit, pi, e, sel, guard in self.guarded:
                try:
                    if not guard(*sel):
                        failed |= bit
                except EvaluationError as err:
                    raise net._abort(err, net.processes[pi], e, "guard") from None
        hit = self.cache.get(failed)
        if hit is None:
            hit = self.cache[failed] = self.moves(net, failed)
        moves, urgent_sync, (delay_load, delay_read, delay_learned) = hit
        if cost is not None:
            return self._with_cost(net, state, moves, urgent_sync, cost)
        out = []
        for move, new, updates, invs, ctrl, load, read, learned in moves:
            if learned is not None and learned.on:
                effect = learned.effect(state)
                if effect is not MISS:
                    if effect is not None:
                        out.append((effect(state), ctrl, move, None))
                    continue
            if load is not None:
                load(state)
            for update, sel, pi, e in updates:
                try:
                    update(*sel)
                except EvaluationError as err:
                    raise net._abort(err, net.processes[pi], e, "update") from None
            try:
                if invs:
                    ok = True
                    for inv in invs:
                        if not inv():
                            ok = False
                            break
                    if not ok:
                        continue
                nxt = new + read(state)
            except EvaluationError as err:
                raise net._abort(err, net.processes[move[0][0]], move[0][1], "invariant") from None
            out.append((nxt, ctrl, move, None))
        if self.delay_ok and not urgent_sync:
            if delay_learned is not None and delay_learned.on:
                effect = delay_learned.effect(state)
                if effect is not MISS:
                    if effect is not None:
                        out.append((effect(state), True, None, None))
                    return out
            if delay_load is not None:
                delay_load(state)
            net._delay()
            try:
                for inv in self.delay_invariants:
                    if not inv():
                        return out
                out.append((self.locs + delay_read(state), True, None, None))
            except EvaluationError as err:
                raise VerificationAborted(f"{net.path}: invariant after a delay: {err}") from None
        return out

    def _with_cost(self, net: "Network", state: tuple, moves, urgent_sync: bool, cost) -> list:
        """The successors with the change of the cost clock ``cost[0]`` along each (minE / maxE): the
        whole state is loaded before each move and the clock set to a probe value."""
        unpack, ns, pack = net._unpack, net.ns, net._pack
        out = []
        for move, new, updates, invs, ctrl, _, _, _ in moves:
            unpack(state)
            ns[cost[0]] = _PROBE
            for update, sel, pi, e in updates:
                try:
                    update(*sel)
                except EvaluationError as err:
                    raise net._abort(err, net.processes[pi], e, "update") from None
            try:
                ok = True
                for inv in invs:
                    if not inv():
                        ok = False
                        break
                if not ok:
                    continue
                nxt = new + pack()
            except EvaluationError as err:
                raise net._abort(err, net.processes[move[0][0]], move[0][1], "invariant") from None
            out.append((nxt, ctrl, move, _probed(ns[cost[0]])))
        if self.delay_ok and not urgent_sync:
            unpack(state)
            rate = cost_rate(net.path, cost, self.locs)
            net._delay()
            try:
                ok = True
                for inv in self.delay_invariants:
                    if not inv():
                        ok = False
                        break
                if ok:
                    out.append((self.locs + pack(), True, None, ("d", rate)))
            except EvaluationError as err:
                raise VerificationAborted(f"{net.path}: invariant after a delay: {err}") from None
        return out


def _runner(updates: tuple, invs: list):
    """A move's code: its updates in order, then whether the target's invariants hold."""
    def run(_updates=tuple(updates), _invs=tuple(invs)):
        for update, sel, _, _ in _updates:
            update(*sel)
        for inv in _invs:
            if not inv():
                return False
        return True
    return run


def _guard_runner(guarded: tuple):
    """A location vector's guards: the bits of those that fail."""
    def run(_guarded=guarded):
        failed = 0
        for bit, _, _, sel, guard in _guarded:
            if not guard(*sel):
                failed |= bit
        return failed
    return run


def _delay_runner(net: "Network", invs: list):
    """The delay's code: every clock advances, then whether the invariants hold."""
    def run(_net=net, _invs=tuple(invs)):
        _net._delay()
        for inv in _invs:
            if not inv():
                return False
        return True
    return run


def _has_clock(t: VT) -> bool:
    """Whether ``t`` has a clock leaf that is part of the state (not a hybrid clock)."""
    if t.kind == "array":
        return _has_clock(t.elem)
    if t.kind == "struct":
        return any(_has_clock(ft) for _, ft in t.fields)
    return t.kind == "clock" and not t.hybrid


def _union(net: "Network", fns: list) -> Optional[frozenset]:
    """The state variables any of ``fns`` may touch (None when one of them cannot be said)."""
    out: frozenset = frozenset()
    for fn in fns:
        t = net.touched(fn)
        if t is None:
            return None
        out |= t
    return out


_PROBE = 1.0e6


def _probed(v: float):
    """How an edge changed the cost clock that was set to ``_PROBE``: ('+', c) adds c, ('=', c) sets it."""
    if v != v:
        return ("?", v)
    if abs(v - _PROBE) < _PROBE / 2:
        return ("+", v - _PROBE)
    if abs(v) < _PROBE / 2:
        return ("=", v)
    return ("?", v)


def _visible_clk(v):
    """A clock leaf read back while a move's effect is learned (a hidden leaf as it is)."""
    return v if type(v) is Hidden else _clk(v)


def _clk(v: float) -> int:
    iv = int(v)
    if iv != v:
        raise EvaluationError(f"clock value {v} is not an integer: the digitised semantics needs integer "
                              "clock assignments")
    return iv


# ======================================================================= building
#: the return types of the functions a label compiles to
_LABEL_TYPES = {"bool": CHECKED_BOOL, "void": CHECKED_VOID, "double": CHECKED_DOUBLE, "int": CHECKED_INT}


class _Builder:
    def __init__(self, source, extra_clock_constants=(), native: bool = True, native_budget=None):
        self.native = native
        self.native_budget = native_budget
        self.path = os.fspath(source) if isinstance(source, os.PathLike) or not str(source).lstrip().startswith(
            "<") else "model"
        try:
            self.model = read_model(os.fspath(source) if isinstance(source, os.PathLike) else source)
        except ModelXmlError as e:
            raise InputError(f"{self.path}:{e.line}:{e.col}: {e.message}") from None
        except OSError as e:
            raise InputError(f"cannot read the model {self.path}: {e.strerror or e}") from None
        self.net = Network()
        self.net.model = self.model
        self.net.path = self.path
        self.constants = [int(c) for c in extra_clock_constants]

    # positions ----------------------------------------------------------------------
    def where(self, origin, line: int, col: int) -> str:
        src = self.model.source
        if src is not None and origin is not None and line:
            fl, fc = src.position(origin, line, col or 1)
            return f"{self.path}:{fl}:{fc}"
        return f"{self.path}:{line}:{col}" if line else self.path

    def refuse(self, message: str, origin=None, line: int = 0, col: int = 0, xml_line: Optional[int] = None):
        if origin is None and xml_line:
            raise UnsupportedModel(f"{self.path}:{xml_line}:1: {message}")
        raise UnsupportedModel(f"{self.where(origin, line, col)}: {message}")

    # -------------------------------------------------------------------------------
    def build(self) -> Network:
        m = self.model
        diags: list = []
        self.checked = Checker(diags, evaluation=True).check(m)  # every tree typed, once
        self._refuse_errors(diags)
        try:
            ev = Evaluator(checked=self.checked)
        except EvaluationError as e:
            self.refuse(e.message, m.declaration_origin, e.line, e.col)
        net = self.net
        net.evaluator = ev
        net.checked = self.checked
        net.ns = ev._ns
        net.ns["_clk"] = _clk
        net.ns["_HNAN"] = math.nan
        net.global_scope = ev._global
        self.module = ev._module
        self.chan_flags: dict[str, tuple] = {}
        self._channel_flags(self.checked.declarations, "g_")
        self._channel_flags(self.checked.system, "g_")
        variables = []
        self._collect_vars(ev._global, "", variables)
        system = self._system_line()
        templates = {t.name: t for t in m.templates}
        for k, (name, line, col) in enumerate(system):
            inst = ev._instances.get(name)
            if inst is not None:
                if inst.params:
                    self.refuse(f"partial instantiation '{name}' (a parameterised process set) is not supported",
                                m.system_origin, inst.line, inst.col)
                tm = templates.get(inst.template)
                if tm is None:
                    self.refuse(f"process '{name}': no template '{inst.template}'", m.system_origin, line, col)
                args = inst.args
            else:
                tm = templates.get(name)
                if tm is None:
                    self.refuse(f"'{name}' in the system line is neither a process nor a template",
                                m.system_origin, line, col)
                if tm.parameter.strip():
                    self.refuse(f"template '{name}' has parameters: the system line lists every instance "
                                "of it, which is not supported; instantiate it by name",
                                m.system_origin, line, col)
                args = []
            proc = self._process(k, name, tm, args, variables)
            net.processes.append(proc)
        # clock constants: guards and invariants were checked while compiling them
        net.clock_bound = max(self.constants, default=0)
        net.builder = self
        from .memo import install_kernels, memoise
        scopes = [ev._global] + [p.scope for p in net.processes]
        net.kernels = install_kernels(net.ns, scopes, self.module, self.native_budget) if self.native else None
        net.native = sorted(net.kernels.wrappers) if net.kernels is not None else []
        net.memoised = memoise(net.ns, scopes)
        net.compile_layout(variables)
        for p in net.processes:  # what every label may touch (see Network.touched), before any query
            for loc in p.locations:
                if loc.invariant is not None:
                    net.touched(loc.invariant)
            for edges in p.edges:
                for e in edges:
                    for fn in (e.guard, e.update):
                        if fn is not None:
                            net.touched(fn)
        locs = [p.init for p in net.processes]
        try:
            if not net.invariants_hold(locs):
                raise UnsupportedModel(f"{self.path}: the initial state violates an invariant")
            net.initial = net.pack(locs)
        except EvaluationError as e:
            raise VerificationAborted(f"{self.path}: the initial state: {e}") from None
        return net

    def _refuse_errors(self, diags: list) -> None:
        """Refuse the model with the checker's first error (its XML position), if it has one."""
        d = next((d for d in diags if d.severity == "error"), None)
        if d is None:
            return
        if self.model.source is not None:
            d = locate_diagnostic(d, self.model)
        if d.file_line:
            raise UnsupportedModel(f"{self.path}:{d.file_line}:{d.file_column or 1}: {d.where}: {d.message}")
        pos = f":{d.line}:{d.column}" if d.line else ""
        raise UnsupportedModel(f"{self.path}: {d.where}{pos}: {d.message}")

    def _system_line(self) -> list:
        sys_decls = [d for d in self.checked.system if isinstance(d, SystemDecl)]
        if not sys_decls:
            self.refuse("the system declarations have no 'system' line", self.model.system_origin, 1, 1)
        return list(sys_decls[-1].names)

    def _channel_flags(self, decls, prefix: str) -> None:
        """(broadcast, urgent) of every channel (or channel array) the typed ``decls`` declare."""
        for d in decls:
            if isinstance(d, VarDecl) and d.declared is not None:
                t = d.declared
                while t.kind == "array":
                    t = t.elem
                if t.kind == "chan":
                    self.chan_flags[prefix + d.name] = (t.broadcast, t.urgent)

    def _collect_vars(self, scope: Scope, owner: str, out: list, own=None) -> None:
        for name, s in scope.names.items():
            if own is not None and not s.py.startswith(own):
                continue  # a reference parameter: the global it names
            if s.kind == "gvar" and not s.t.const:
                out.append((s.py, s.t, f"{owner}{name}"))
            elif s.kind == "chan":
                flags = self.chan_flags.get(s.py, (False, False))
                size = 1
                t = s.t
                while t.kind == "array":
                    size *= t.size
                    t = t.elem
                self.net.channels[s.py] = Channel(s.py, flags[0], flags[1], size)

    # ----------------------------------------------------------------- processes
    def _process(self, k: int, name: str, tm, args: list, variables: list) -> Process:
        """Process ``k``: an instance of template ``tm``, its parameters bound to ``args``; the checker types
        the template's trees for this instance (its constant parameters fix the ranges and sizes that
        depend on them) and they are compiled as typed."""
        ev = self.net.evaluator
        scope = Scope(ev._global)
        generic = self.checked.template(tm.name)
        nparams = len(generic.parameters) if generic is not None else 0
        if nparams != len(args):
            self.refuse(f"process '{name}': {len(args)} argument(s) for {nparams} parameter(s) of "
                        f"{tm.name}", self.model.system_origin, 0, 0)
        given = iter(args)

        def bind(p, ctype):
            a = next(given)
            try:
                t = vt_of(ctype, p)
            except EvaluationError as e:
                self.refuse(e.message, tm.parameter_origin, e.line, e.col)
            if p.ref:
                target = ev._global.lookup(a.value) if isinstance(a, Expr) and a.kind == "id" else None
                if target is None or target.kind not in ("gvar", "const", "chan"):
                    self.refuse(f"process '{name}': reference parameter '{p.name}' needs the name of a global "
                                "variable or channel", self.model.system_origin, a.line, a.col)
                scope.names[p.name] = target
                return None
            if t.kind == "chan":
                self.refuse(f"process '{name}': channel parameter '{p.name}' must be a reference (&)",
                            tm.parameter_origin, p.line, p.col)
            py = f"P{k}_{p.name}"
            try:
                self.net.ns[py] = ev._argument(a, t, f"process {name} parameter {p.name}")
            except EvaluationError as e:
                self.refuse(e.message, self.model.system_origin, e.line, e.col)
            scope.names[p.name] = Sym("const" if t.const and t.scalar else "gvar", py, t, self.net.ns[py])
            return self.net.ns[py]

        if generic is not None and not types_name_locals(generic, self.checked.scope):
            typed = generic  # no type depends on this instance's arguments: the trees checked once
            for p in generic.parameters:
                bind(p, p.declared)
        else:
            typed, diags = check_instance(self.checked, tm, bind, evaluation=True)
            self._refuse_errors(diags)
        self._channel_flags(typed.declarations, f"T{k}_")
        try:
            self.module.declare(list(typed.declarations), scope, prefix=f"T{k}_")
        except EvaluationError as e:
            self.refuse(f"template {tm.name}: {e.message}", tm.declaration_origin, e.line, e.col)
        self._collect_vars(scope, f"{name}.", variables, own=(f"P{k}_", f"T{k}_"))
        labels = {(eid, kind): tree for eid, kind, tree in typed.labels}
        proc = Process(name, tm.name, [], 0, [], scope, typed)
        self._proc_name = name
        ids = {}
        for i, loc in enumerate(tm.locations):
            ids[loc.id] = i
            proc.locations.append(Location(loc.name or loc.id, loc.id, loc.urgent, loc.committed))
        if tm.branchpoints:
            self.refuse(f"template {tm.name}: branchpoints (probabilistic branches) are not supported by "
                        "symbolic verification", xml_line=tm.branchpoints[0].xml_line)
        if tm.init not in ids:
            self.refuse(f"template {tm.name} has no initial location", xml_line=tm.xml_line)
        proc.init = ids[tm.init]
        for i, loc in enumerate(tm.locations):
            for lb in loc.labels:
                if lb.kind == "invariant" and lb.text.strip():
                    proc.locations[i].invariant = self._invariant(k, tm, lb, labels[(loc.id, "invariant")], scope)
                    proc.locations[i].rates = dict(self._rates)
                elif lb.kind not in ("comments", "exponentialrate", "invariant", ""):
                    self.refuse(f"location label '{lb.kind}' is not supported", lb.origin, 1, 1,
                                xml_line=lb.xml_line)
        proc.edges = [[] for _ in proc.locations]
        for j, tr in enumerate(tm.transitions):
            if tr.source not in ids or tr.target not in ids:
                self.refuse(f"template {tm.name}: transition {tr.id} does not connect two locations",
                            xml_line=tr.xml_line)
            e = self._edge(k, tm, tr, labels, ids[tr.source], ids[tr.target], scope)
            proc.edges[e.source].append(e)
        return proc

    # ----------------------------------------------------------------- labels
    def _sel_scope(self, scope: Scope, selects: list) -> Scope:
        s = Scope(scope)
        for name, lo, hi in selects:
            s.names[name] = Sym("local", f"l_{name}", VT("int", lo, hi, const=True))
        return s

    def _function(self, body: Stmt, ret: str, selects: list, scope: Scope, k: int, lb, what: str):
        self.module.counter += 1
        fname = f"_lbl{self.module.counter}"
        params = []
        for n, lo, hi in selects:  # the select variables, typed as the checker typed them
            p = VarDecl(0, 0, TypeSpec(0, 0, "int", ("const",)), n)
            p.declared = Type("int", lo, hi, const=True)
            params.append(p)
        rt = TypeSpec(0, 0, ret)
        rt.resolved = _LABEL_TYPES[ret]
        d = FuncDecl(body.line, body.col, rt, fname, params, body)
        try:
            self.module.declare_func(d, scope, prefix=f"T{k}_")
        except EvaluationError as e:
            self.refuse(f"{what}: {e.message}", lb.origin, e.line, e.col, xml_line=lb.xml_line)
        fn = self.net.ns[scope.names[fname].py]
        fn.label_sym = scope.names[fname]  # its declaration: which state variables it may touch
        return fn

    @staticmethod
    def _kind(e: Expr) -> Optional[str]:
        """'clock' / 'hybrid' when ``e`` names a clock (variable, field, array element: the checker's type),
        else None."""
        t = e.type
        if e.kind in ("id", "member", "index") and t is not None and t.kind == "clock":
            return "hybrid" if t.hybrid else "clock"
        return None

    def _contains_clock(self, e) -> Optional[Expr]:
        if not isinstance(e, Expr):
            return None
        if self._kind(e):
            return e
        for a in e.args:
            r = self._contains_clock(a)
            if r is not None:
                return r
        return None

    def check_clocks(self, e, scope: Scope, lb, what: str) -> None:
        """Accept only closed, non-diagonal clock constraints against integer constants."""
        if not isinstance(e, Expr):
            return
        if e.kind == "binary" and e.op in CMP:
            a, b = e.args
            ka, kb = self._kind(a), self._kind(b)
            if ka or kb:
                if "hybrid" in (ka, kb):
                    self.refuse(f"{what}: a constraint on a hybrid clock cannot be verified symbolically "
                                "(UPPAAL abstracts hybrid clocks away)", lb.origin, e.line, e.col, lb.xml_line)
                if ka and kb:
                    self.refuse(f"{what}: clock differences (diagonal constraints) are not digitised",
                                lb.origin, e.line, e.col, lb.xml_line)
                if e.op in ("<", ">", "!="):
                    self.refuse(f"{what}: strict clock constraint '{e.op}': integer-time verification "
                                "is exact only for closed constraints (<=, >=, ==)", lb.origin, e.line, e.col,
                                lb.xml_line)
                other = b if ka else a
                c = self._contains_clock(other)
                if c is not None:
                    self.refuse(f"{what}: clock in a clock bound", lb.origin, c.line, c.col, lb.xml_line)
                self.constants.append(self._bound(other, scope, lb, what))
                return
        if self._kind(e) == "clock":
            self.refuse(f"{what}: a clock outside a simple constraint 'x ~ c' cannot be digitised",
                        lb.origin, e.line, e.col, lb.xml_line)
        if e.kind == "binary" and e.op in ("||", "imply") or e.kind == "unary" and e.op in ("!", "not"):
            c = self._contains_clock(e)
            if c is not None:
                self.refuse(f"{what}: clock constraints under '{e.op}' are not supported", lb.origin,
                            e.line, e.col, lb.xml_line)
        for a in e.args:
            self.check_clocks(a, scope, lb, what)

    def _bound(self, e: Expr, scope: Scope, lb, what: str) -> int:
        fc = FunctionCompiler(self.module, None)
        try:
            r = fc.expr(e, scope)
            if r.value is None:
                v = self.module.run_expr(fc, fc.need(r, "'0:0'"), "clock bound")
            else:
                v = r.value
        except EvaluationError:
            self.refuse(f"{what}: a clock bound must be a constant expression", lb.origin, e.line, e.col,
                        lb.xml_line)
        if isinstance(v, float) and v != int(v) or not isinstance(v, (int, float, bool)):
            self.refuse(f"{what}: clock bound {v} is not an integer: digitisation cannot treat it exactly",
                        lb.origin, e.line, e.col, lb.xml_line)
        if v < 0:
            self.refuse(f"{what}: negative clock bound {v}", lb.origin, e.line, e.col, lb.xml_line)
        return int(v)

    def _hybrid_key(self, e: Expr, scope: Scope, k: int) -> Optional[str]:
        """``D`` / ``obs13.vars.x``: the name of a hybrid clock as queries write it."""
        if e.kind == "id":
            s = scope.lookup(e.value)
            if s is None:
                return None
            own = s.py.startswith((f"P{k}_", f"T{k}_"))
            return f"{self._proc_name}.{e.value}" if own else e.value
        if e.kind == "member":
            base = self._hybrid_key(e.args[0], scope, k)
            return None if base is None else f"{base}.{e.value}"
        if e.kind == "index" and e.args[1].kind == "int":
            base = self._hybrid_key(e.args[0], scope, k)
            return None if base is None else f"{base}[{e.args[1].value}]"
        return None

    def compile_rate(self, entry):
        rhs, scope, k, lb = entry
        return self._function(Stmt(rhs.line, rhs.col, "return", rhs), "double", [], scope, k, lb, "clock rate")

    def _invariant(self, k: int, tm, lb, e: Expr, scope: Scope):
        """The invariant ``e`` (typed) of a location of process ``k``: its clock rates kept apart."""
        self._rates = {}
        keep = []
        for c in _conjuncts(e):
            d = _deriv_of(c)
            if d is not None:
                kind = self._kind(d)
                if kind == "hybrid":
                    key = self._hybrid_key(d, scope, k)
                    if key is not None:
                        rhs = c.args[1] if c.args[0].kind == "deriv" else c.args[0]
                        self._rates[key] = (rhs, scope, k, lb)
                    continue  # the ODE of a hybrid clock: abstracted away symbolically
                self.refuse("a clock rate (x') on a clock that is not hybrid is not supported by the "
                            "digitised semantics", lb.origin, c.line, c.col, lb.xml_line)
            self.check_clocks(c, scope, lb, "invariant")
            keep.append(c)
        if not keep:
            return None
        body = keep[0]
        for c in keep[1:]:
            body = Expr(body.line, body.col, "binary", "&&", [body, c], type=CHECKED_BOOL)
        return self._function(Stmt(body.line, body.col, "return", body), "bool", [], scope, k, lb, "invariant")

    def _edge(self, k: int, tm, tr, typed: dict, src: int, dst: int, scope: Scope) -> Edge:
        """The edge ``tr`` of process ``k`` from its typed labels (``typed``: (element id, kind) -> tree)."""
        selects, guard, sync, update = [], None, None, None
        labels = {}
        for lb in tr.labels:
            if lb.kind in ("comments", "testcode") or not lb.text.strip():
                continue
            if lb.kind == "probability":
                self.refuse("probabilistic weights are not supported by symbolic verification", lb.origin, 1, 1,
                            lb.xml_line)
            if lb.kind not in ("select", "guard", "synchronisation", "assignment"):
                self.refuse(f"edge label '{lb.kind}' is not supported", lb.origin, 1, 1, lb.xml_line)
            labels[lb.kind] = lb
        lscope = scope
        if "select" in labels:
            lb = labels["select"]
            for name, ts, line, col in typed.get((tr.id, "select"), ()):
                try:
                    t = declared(ts)
                except EvaluationError as e:
                    self.refuse(f"select: {e.message}", lb.origin, e.line, e.col, lb.xml_line)
                if t.kind != "int":
                    self.refuse("select: only bounded integer types can be selected", lb.origin, line, col,
                                lb.xml_line)
                selects.append((name, t.lo, t.hi))
            lscope = self._sel_scope(scope, selects)
        if "guard" in labels:
            lb = labels["guard"]
            ge = typed.get((tr.id, "guard"))
            if ge is not None:
                self.check_clocks(ge, lscope, lb, "guard")
                guard = self._function(Stmt(ge.line, ge.col, "return", ge), "bool", selects, scope, k, lb,
                                       "guard")
        channel, chan_index, send = None, None, False
        if "synchronisation" in labels:
            lb = labels["synchronisation"]
            r = typed.get((tr.id, "synchronisation"))
            if r is not None:
                ce, direction = r
                send = direction == "!"
                channel, chan_index = self._channel(ce, lscope, selects, scope, k, lb)
        if "assignment" in labels:
            lb = labels["assignment"]
            updates = typed.get((tr.id, "assignment"))
            if updates:
                for u in updates:
                    c = self._deriv_anywhere(u)
                    if c is not None:
                        self.refuse("update: clock rates in updates are not supported", lb.origin, c.line, c.col,
                                    lb.xml_line)
                u0 = updates[0]
                update = self._function(Stmt(u0.line, u0.col, "block", body=[Stmt(u.line, u.col, "expr", u)
                                                                             for u in updates]),
                                        "void", selects, scope, k, lb, "update")
        return Edge(k, src, dst, tuple(selects), guard, channel, chan_index, send, update, tr.controllable, tr.id)

    def _deriv_anywhere(self, e):
        if not isinstance(e, Expr):
            return None
        if e.kind == "deriv":
            return e
        for a in e.args:
            r = self._deriv_anywhere(a)
            if r is not None:
                return r
        return None

    def _channel(self, ce: Expr, lscope: Scope, selects, scope, k, lb):
        indices = []
        base = ce
        while base.kind == "index":
            indices.append(base.args[1])
            base = base.args[0]
        if base.kind != "id":
            self.refuse("synchronisation: expected a channel name", lb.origin, ce.line, ce.col, lb.xml_line)
        s = lscope.lookup(base.value)
        if s is None or s.kind != "chan":
            self.refuse(f"synchronisation: '{base.value}' is not a channel", lb.origin, base.line, base.col,
                        lb.xml_line)
        ch = self.net.channels.get(s.py)
        if ch is None:
            flags = self.chan_flags.get(s.py, (False, False))
            size, t = 1, s.t
            while t.kind == "array":
                size *= t.size
                t = t.elem
            ch = self.net.channels[s.py] = Channel(s.py, flags[0], flags[1], size)
        if not indices:
            return s.py, None
        indices.reverse()
        dims, t = [], s.t
        while t.kind == "array":
            dims.append(t.size)
            t = t.elem
        if len(dims) != len(indices):
            self.refuse("synchronisation: index every dimension of the channel array", lb.origin, ce.line,
                        ce.col, lb.xml_line)
        flat = None
        for idx, n in zip(indices, dims):
            flat = idx if flat is None else Expr(idx.line, idx.col, "binary", "+", [
                Expr(idx.line, idx.col, "binary", "*", [flat, Expr(idx.line, idx.col, "int", value=n,
                                                                   type=CHECKED_INT)], type=CHECKED_INT), idx],
                type=CHECKED_INT)
        fn = self._function(Stmt(ce.line, ce.col, "return", flat), "int", selects, scope, k, lb, "channel index")
        total = ch.size

        def index(*sel, _fn=fn, _n=total):
            i = _fn(*sel)
            if not 0 <= i < _n:
                raise EvaluationError(f"channel index {i} out of range [0,{_n - 1}]")
            return i
        return s.py, index


def _conjuncts(e: Expr) -> list:
    if e.kind == "binary" and e.op in ("&&", "and"):
        return _conjuncts(e.args[0]) + _conjuncts(e.args[1])
    return [e]


def _deriv_of(e: Expr) -> Optional[Expr]:
    """The clock of ``x' == e`` (either side), else None."""
    if e.kind == "binary" and e.op == "==":
        for a in e.args:
            if a.kind == "deriv":
                return a.args[0]
    if e.kind == "deriv":
        return e.args[0]
    return None


def build_network(source, clock_constants=(), native: bool = True, native_budget=None) -> Network:
    """Compile an UPPAAL XML model (path or text).  ``clock_constants``: integer constants the queries
    compare clocks with (they raise the clock ceiling).  ``native``: run the stateless functions that
    qualify as numba kernels once they have cost ``native_budget`` CPU seconds in generated Python
    (None: the default of :func:`~commonupproad.uppaal.evaluate.native.compile_native`; 0: at once);
    False: only the generated Python."""
    return _Builder(source, clock_constants, native, native_budget).build()


def synchronised_moves(channels, internal: list, sends: dict, recvs: dict) -> tuple[list, bool]:
    """The moves of one state: each internal edge alone; each sender of a handshake channel with each receiver
    of another process; each sender of a broadcast channel with one receiver from every other process that has
    one (all combinations).  ``sends``/``recvs``: the enabled edges ``(process, edge, select)`` by channel key.
    Returns (moves, whether a move synchronises on an urgent channel)."""
    moves = list(internal)
    urgent_sync = False
    for key, senders in sends.items():
        ch = channels[key[0]]
        receivers = recvs.get(key, [])
        if ch.broadcast:
            for snd in senders:
                by_proc: dict[int, list] = {}
                for r in receivers:
                    if r[0] != snd[0]:
                        by_proc.setdefault(r[0], []).append(r)
                groups = [by_proc[k] for k in sorted(by_proc)]
                for combo in itertools.product(*groups):
                    moves.append((snd,) + combo)
                urgent_sync |= ch.urgent
        else:
            for snd in senders:
                for r in receivers:
                    if r[0] != snd[0]:
                        moves.append((snd, r))
                        urgent_sync |= ch.urgent
    return moves, urgent_sync


def cost_rate(path, cost, locs) -> float:
    """The cost clock's rate in the location vector ``locs``: that of the first process whose location sets one
    (``cost[1]``: (process, location) -> rate function), else 1 (a hybrid clock without a rate grows like a
    clock)."""
    for pi, li in enumerate(locs):
        fn = cost[1].get((pi, li))
        if fn is not None:
            try:
                return float(fn())
            except EvaluationError as err:
                raise VerificationAborted(f"{path}: the rate of the cost: {err}") from None
    return 1.0
