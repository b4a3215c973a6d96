"""The verifier: a model, its queries, one explored graph shared by them, strategies by name."""
from __future__ import annotations

import math
import os
import time
from pathlib import Path
from typing import Optional, Sequence

from ...engine.deadline import Deadline, Ticker, TimeLimitReached
from ...errors import InputError
from ..lang import formula as A
from ...query.model import QueryResult
from ..lang.query import QuerySyntaxError, parse_query, parse_query_file
from . import graph as G
from .network import Network, build_network
from .queries import PropertyCompiler, Strategy, UnsupportedQuery, checked_model

SATISFIED, NOT_SATISFIED, INCONCLUSIVE = "satisfied", "not satisfied", "inconclusive"


class VerifierQuery:
    """One parsed query with where it came from (``file:line``)."""

    def __init__(self, query: A.Query, where: str, index: int, source: Optional[str] = None):
        self.query = query
        self.where = where
        self.source = source  # the file (or ``-q N``, ``model query N``) without the line
        self.index = index
        self.compiled: dict = {}
        self.error: Optional[str] = None


def read_queries(path: Optional[Path] = None, texts: Sequence[str] = ()) -> list[VerifierQuery]:
    """Queries of a ``.q`` file (or of the model's <queries> when given none) plus ``-q`` texts."""
    out = []
    if path is not None:
        try:
            text = Path(path).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as e:
            raise InputError(f"cannot read queries {path}: {getattr(e, 'strerror', None) or e}") from None
        try:
            qf = parse_query_file(text)
        except QuerySyntaxError as e:
            raise InputError(f"{path}:{e.line}:{e.column}: {e.message}") from None
        for q in qf.queries:
            out.append(VerifierQuery(q, f"{Path(path).name}:{q.line}", len(out) + 1, Path(path).name))
    for k, t in enumerate(texts, 1):
        try:
            q = parse_query(t)
        except QuerySyntaxError as e:
            raise InputError(f"-q {k}:{e.line}:{e.column}: {e.message}") from None
        out.append(VerifierQuery(q, f"-q {k}", len(out) + 1, f"-q {k}"))
    return out


def model_queries(net: Network) -> list[VerifierQuery]:
    out = []
    for k, q in enumerate(net.model.queries, 1):
        text = q.formula.strip()
        if not text or all(line.strip().startswith("//") for line in text.splitlines()):
            continue
        try:
            parsed = parse_query(text)
        except QuerySyntaxError as e:
            v = VerifierQuery(None, f"model query {k}", len(out) + 1)
            v.error = f"model query {k}:{e.line}:{e.column}: {e.message}"
            out.append(v)
            continue
        out.append(VerifierQuery(parsed, f"model query {k}", len(out) + 1, f"model query {k}"))
    return out


class Verifier:
    """Answers queries on one model.  The graph is explored once, on the first query that needs it,
    with the clock ceiling of every query given to :meth:`prepare`."""

    def __init__(self, model, limits: G.Limits = G.Limits(), network: Optional[Network] = None, seed: int = 0):
        self.t_build = time.perf_counter()
        self.net = network if network is not None else build_network(model)
        self.t_build = time.perf_counter() - self.t_build
        self.limits = limits
        self.graph: Optional[G.Graph] = None
        self.strategies: dict[str, Strategy] = {}
        self.cpu: dict[int, float] = {}  # CPU seconds per query index (verifyta's "CPU user time")
        self.cache: Optional[G.SuccessorCache] = None
        self.on_the_fly = True
        self.deadline: Optional[Deadline] = None  # of the query being answered
        self.unfinished: set = set()  # strategies whose defining query was inconclusive
        self.seed = seed  # of simulate
        self.checked = None  # the model's typed syntax trees, in whose scope queries are typed

    # ------------------------------------------------------------------ preparation
    def prepare(self, queries: Sequence[VerifierQuery]) -> None:
        """Compile every query's state properties (errors are kept per query) and raise the clock
        ceiling to their constants, before anything is explored."""
        bound = self.net.clock_bound
        for vq in queries:
            if vq.query is None or vq.error:
                continue
            try:
                if self.checked is None:
                    self.checked = checked_model(self.net)
                pc = PropertyCompiler(self.net, vq.where, vq.source, self.checked)
                pc.at.append((vq.query.line, 1))  # the query itself: where its refusals point
                vq.compiled = self._compile(vq.query, pc)
                bound = max([bound] + pc.constants)
            except (UnsupportedQuery, InputError) as e:
                vq.error = str(e)
        if self.graph is None:
            self.net.set_clock_bound(bound)

    def _compile(self, q: A.Query, pc: PropertyCompiler) -> dict:
        f = q.formula
        if isinstance(f, A.Control):
            f = f.formula
            if f.quantifier != "A":
                pc.fail("control: E... is not a timed-game objective; use control: A[] / A<> / A[ U ]")
        if isinstance(f, A.PathFormula):
            out = {"body": pc.compile(f.body)}
            if f.until is not None:
                out["until"] = pc.compile(f.until)
            return out
        if isinstance(f, A.Optimize):
            if f.steps:
                pc.fail("minE/maxE with a step bound [#<=N] is not answered symbolically")
            from .optimize import compile_optimize
            return compile_optimize(self.net, f, pc)
        if isinstance(f, A.Simulate):
            return _compile_simulate(q, f, pc)
        if isinstance(f, A.Estimate):
            pc.fail("E[<=T; N] (max: ...): statistical (SMC) estimates are not answered by symbolic "
                    "verification")
        if isinstance(f, (A.SaveStrategy, A.LoadStrategy)):
            pc.fail(f"{'saveStrategy' if isinstance(f, A.SaveStrategy) else 'loadStrategy'}: strategy files "
                    "are not supported by the network verifier")
        pc.fail(f"unsupported query {type(f).__name__}")

    # ------------------------------------------------------------------ exploration
    def explore(self) -> G.Graph:
        """The graph, explored without the cost clock's changes (a minE/maxE query works them out)."""
        if self.graph is None:
            was, self.net.with_cost = self.net.with_cost, False
            try:
                self.graph = G.explore(self.net, self.limits, cache=self._cache())
            finally:
                self.net.with_cost = was
            self.cache = None  # the graph holds everything now
        return self.graph

    def _cache(self) -> G.SuccessorCache:
        if self.cache is None:
            self.cache = G.SuccessorCache(self.net)
        return self.cache

    def _search(self, vq: VerifierQuery):
        """E<> / A[] / E[] before the graph exists: an on-the-fly search that stops at a witness."""
        q = vq.query
        f = q.formula
        if not self.on_the_fly or self.graph is not None or q.under or not isinstance(f, A.PathFormula) or \
                "deadlock" in q.text:
            return None
        body = vq.compiled["body"]
        kind = (f.quantifier, f.operator)
        was, self.net.with_cost = self.net.with_cost, False  # the searches need no cost clock
        try:
            return self._search_kind(kind, body)
        finally:
            self.net.with_cost = was

    def _search_kind(self, kind, body):
        if kind == ("E", "<>"):
            found, n, why = G.search_reach(self.net, body, self.limits, self._cache())
            verdict = {True: SATISFIED, False: NOT_SATISFIED, None: INCONCLUSIVE}[found]
            what = "a reachable state satisfies it" if found else ""
        elif kind == ("A", "[]"):
            found, n, why = G.search_reach(self.net, lambda s: not body(s), self.limits, self._cache())
            verdict = {True: NOT_SATISFIED, False: SATISFIED, None: INCONCLUSIVE}[found]
            what = "a reachable state violates it" if found else ""
        elif kind == ("E", "[]"):
            found, n, why = G.search_globally(self.net, body, self.limits, self._cache())
            verdict = {True: SATISFIED, False: NOT_SATISFIED, None: INCONCLUSIVE}[found]
            what = "a path along which it always holds (to a loop or a deadlock)" if found else ""
        else:
            return None
        notes = [f"on-the-fly search: {n} states" + (f"; {what}" if what else "")]
        if why:
            notes.append(f"search stopped: {why}")
        return verdict, n, notes

    def _values(self, fn, dead_of) -> list:
        g = self.graph
        ns = fn.__globals__
        ns["_dead"] = dead_of
        ticker = Ticker(self.deadline, "evaluating the query's state property")
        out = []
        for s in g.states:
            ticker.tick()
            out.append(bool(fn(s)))
        return out

    # ------------------------------------------------------------------ answering
    def run(self, queries: Sequence[VerifierQuery]) -> list[QueryResult]:
        self.prepare(queries)
        return [self.answer(vq) for vq in queries]

    def answer(self, vq: VerifierQuery) -> QueryResult:
        q = vq.query
        text = q.text if q is not None and q.text else ""
        if vq.error:
            return QueryResult(text, "unsupported", 0.0, 0, notes=(vq.error,))
        t0, c0 = time.perf_counter(), time.process_time()
        self.deadline = self.limits.until(t0)
        try:
            with G.collector_paused():
                return self._answer_in_time(vq, text, t0, c0)
        except TimeLimitReached as stop:
            self.cpu[vq.index] = time.process_time() - c0
            if q.name:
                self.unfinished.add(q.name)
            n = len(self.graph) if self.graph is not None else 0
            return QueryResult(text, INCONCLUSIVE, time.perf_counter() - t0, n, notes=(str(stop),))

    def _answer_in_time(self, vq: VerifierQuery, text: str, t0: float, c0: float) -> QueryResult:
        q = vq.query
        if q.under is not None and q.under in self.unfinished:
            g = self.graph
            why = f" ({g.stopped})" if g is not None and not g.complete and g.stopped else ""
            return QueryResult(text, INCONCLUSIVE, 0.0, len(g) if g is not None else 0,
                               notes=(f"strategy {q.under} is unknown: the query that defines it was "
                                      f"inconclusive{why}",))
        if "simulate" in vq.compiled:
            return self._simulate(vq, text, t0, c0)
        fly = self._search(vq)
        if fly is not None:
            verdict, n, notes = fly
            self.cpu[vq.index] = time.process_time() - c0
            return QueryResult(text, verdict, time.perf_counter() - t0, n, notes=tuple(notes))
        first = self.graph is None
        g = self.explore()
        notes = []
        if first:
            notes.append(f"explored {len(g)} states, {g.transitions} transitions in {g.seconds:.3f} s "
                         f"(digitised time; clocks counted up to {self.net.clock_bound + 1})")
        if not g.complete:
            notes.append(f"exploration stopped: {g.stopped}")
        try:
            verdict, extra = self._answer(vq, g)
        except InputError as e:
            return QueryResult(text, "unsupported", time.perf_counter() - t0, len(g), notes=(str(e),))
        notes += extra.pop("notes", [])
        if q.name and verdict == INCONCLUSIVE:
            self.unfinished.add(q.name)
        self.cpu[vq.index] = time.process_time() - c0
        return QueryResult(text, verdict, time.perf_counter() - t0, len(g), strategy=extra.get("strategy"),
                           value=extra.get("value"), notes=tuple(notes))

    def _simulate(self, vq: VerifierQuery, text: str, t0: float, c0: float) -> QueryResult:
        from .simulate import simulate_network, traces_text

        bound, runs, fns, texts = vq.compiled["simulate"]
        net = self.net
        for fn in fns:
            if fn is not None:
                fn.__globals__["_dead"] = lambda s, _net=net: not _net.successors(s)
        under = vq.query.under
        if under is None:
            rs = simulate_network(net, fns, bound, runs, self.seed, self.deadline, vq.compiled.get("cost"))
        else:
            from .simulate import simulate_graph

            try:
                moves = self._strategy(under)  # defined on the explored graph
            except InputError as e:
                return QueryResult(text, "unsupported", time.perf_counter() - t0, 0, notes=(str(e),))
            g = self.explore()
            rs = simulate_graph(g, moves, fns, bound, runs, self.seed, self.deadline)
        ended = {why: sum(r.ended == why for r in rs) for why in ("bound", "deadlock", "zeno")}
        notes = (f"{runs} random run(s) of at most {bound} time unit(s) (seed {self.seed}"
                 f"{', under ' + under if under else ''}): {ended['bound']} reached the bound, "
                 f"{ended['deadlock']} deadlocked or time-locked, {ended['zeno']} cut after too many moves "
                 "without time passing",)
        if under:
            notes += (f"under {under} the runs follow the explored graph: clocks count up to "
                      f"{net.clock_bound + 1} there",)
        trace = {"expressions": list(texts), "runs": [[[list(p) for p in r.points[k]] for r in rs]
                                                      for k in range(len(texts))],
                 "end": [r.end for r in rs], "ended": [r.ended for r in rs], "moves": [r.moves for r in rs],
                 "text": traces_text(texts, rs)}
        self.cpu[vq.index] = time.process_time() - c0
        return QueryResult(text, SATISFIED, time.perf_counter() - t0, 0, notes=notes, trace=trace)

    def _strategy(self, name: Optional[str]) -> Optional[dict]:
        if name is None:
            return None
        s = self.strategies.get(name)
        if s is None:
            raise InputError(f"no strategy named '{name}' (define it first with 'strategy {name} = ...')")
        return s.moves

    def _answer(self, vq: VerifierQuery, g: G.Graph) -> tuple[str, dict]:
        q, c = vq.query, vq.compiled
        f = q.formula
        succ = G.restrict(g, self._strategy(q.under))

        def dead(s, _succ=succ, _index=g.index):
            return not _succ[_index[s]]

        if isinstance(f, A.Optimize):
            from .optimize import optimize
            return optimize(self, vq, succ)
        control = isinstance(f, A.Control)
        pf = f.formula if control else f
        p = self._values(c["body"], dead)
        qv = self._values(c["until"], dead) if "until" in c else None
        n = len(g)
        if not g.complete:
            return self._partial(pf, control, p, qv, succ, g)
        dl = self.deadline
        if control:
            if pf.operator == "[]":
                win, moves = G.safety_game(succ, p, dl)
                kind = "safety"
            elif pf.operator == "<>":
                win, moves = G.reach_game(succ, [True] * n, p, dl)
                kind = "reach"
            else:
                win, moves = G.reach_game(succ, p, qv, dl)
                kind = "reach"
            ok = win[0]
            extra = {"notes": [f"winning states: {sum(win)} of {n}"]}
            if q.name:
                if ok:
                    self.strategies[q.name] = Strategy(q.name, moves, kind)
                    extra["strategy"] = q.name
                else:
                    extra["notes"].append(f"strategy {q.name} not stored: the game is lost")
            return (SATISFIED if ok else NOT_SATISFIED), extra
        op, quant = pf.operator, pf.quantifier
        if op == "<>" and quant == "E":
            res = G.reach(succ, p, dl)
        elif op == "[]" and quant == "A":
            res = [not x for x in G.reach(succ, [not x for x in p], dl)]
        elif op == "[]" and quant == "E":
            res = G.globally_exists(succ, p, dl)
        elif op == "<>" and quant == "A":
            res = [not x for x in G.globally_exists(succ, [not x for x in p], dl)]
        elif op == "U" and quant == "A":
            res = G.until_all(succ, p, qv, dl)
        else:
            res = G.until_exists(succ, p, qv, dl)
        return (SATISFIED if res[0] else NOT_SATISFIED), {}

    def _partial(self, pf, control, p, qv, succ, g) -> tuple[str, dict]:
        """An incomplete graph answers only what a prefix of the state space can decide."""
        if not control and pf.quantifier == "E" and pf.operator == "<>" and any(p):
            return SATISFIED, {"notes": ["a reachable state satisfies the property"]}
        if not control and pf.quantifier == "A" and pf.operator == "[]" and not all(p):
            return NOT_SATISFIED, {"notes": ["a reachable state violates the property"]}
        return INCONCLUSIVE, {}


#: the most points (runs x (time bound + 1)) one simulate query may keep in memory.
MAX_SIMULATED_POINTS = 50_000_000


def _compile_simulate(q: A.Query, f: A.Simulate, pc: PropertyCompiler) -> dict:
    """``simulate [<=T; N] {e, ...}``: (T, N, compiled expressions, their texts)."""
    from ...query.expressions import unparse

    code, _ = pc.expr(f.bound)
    if "_S" in code:
        pc.fail("the time bound of simulate must be a constant")
    bound = eval(code, dict(pc.ns))
    if bound != int(bound) or bound < 0:
        pc.fail(f"the time bound {bound} of simulate must be a non-negative integer")
    if f.runs < 1:
        pc.fail(f"simulate needs at least one run, got {f.runs}")
    if f.runs * (int(bound) + 1) > MAX_SIMULATED_POINTS:
        pc.fail(f"simulate: {f.runs} runs of {int(bound)} time units would keep more than "
                f"{MAX_SIMULATED_POINTS:.0e} points; ask for fewer runs or a smaller bound")
    from .optimize import _hybrid

    fns, cost = [], None
    for e in f.expressions:
        key, sym = _hybrid(pc.net, e)
        if sym is None:
            fns.append(pc.compile(e))
            continue
        if cost is not None and cost[0] != sym.py:
            pc.fail("simulate: at most one hybrid clock per query (it is integrated along the runs)")
        rates = {}
        for pi, p in enumerate(pc.net.processes):
            for li, loc in enumerate(p.locations):
                entry = loc.rates.get(key)
                if entry is not None:
                    rates[(pi, li)] = pc.net.builder.compile_rate(entry)
        cost = (sym.py, rates)
        fns.append(None)
    if cost is not None and q.under is not None:
        pc.fail("simulate ... under a strategy: hybrid clocks are integrated only in runs of the network "
                "itself (without under)")
    return {"simulate": (int(bound), f.runs, fns, [unparse(e) for e in f.expressions]), "cost": cost}


# ====================================================================== formatting
def format_verifyta(results: Sequence[QueryResult], queries: Sequence[VerifierQuery],
                    cpu: Optional[dict] = None) -> str:
    """verifyta-like lines per query (``cpu``: CPU seconds per query index; else the wall time)."""
    lines = []
    for r, vq in zip(results, queries):
        lines.append(f"Verifying formula {vq.index} at {vq.where}")
        if r.verdict == "unsupported":
            lines.append(f" -- Formula is not supported: {r.notes[0] if r.notes else ''}")
            lines.append("")
            continue
        word = {SATISFIED: "is satisfied", NOT_SATISFIED: "is NOT satisfied"}.get(r.verdict, "may be satisfied "
                                                                                      "(inconclusive)")
        lines.append(f" -- Formula {word}.")
        secs = r.time_s if cpu is None or vq.index not in cpu else cpu[vq.index]
        if r.trace is not None and "text" in r.trace:  # simulate: the runs, as verifyta prints them
            lines += r.trace["text"].rstrip("\n").split("\n")
            lines.append(f" -- CPU user time used : {secs * 1000:.0f} ms")
            lines += [f"    {n}" for n in r.notes]
            lines.append("")
            continue
        if r.value is not None:
            lines.append(f" -- Result: {r.value:.6g}")
        if r.strategy:
            lines.append(f" -- Strategy stored: {r.strategy}")
        lines.append(f" -- States stored : {r.states} states")
        lines.append(f" -- States explored : {r.states} states")
        lines.append(f" -- CPU user time used : {secs * 1000:.0f} ms")
        lines += [f"    {n}" for n in r.notes]
        lines.append("")
    return "\n".join(lines).rstrip("\n")


def run_command(model: Path, queries: Optional[Path], texts: Sequence[str], as_json: bool,
                state_budget: Optional[int], time_limit: Optional[float],
                started: Optional[float] = None, seed: int = 0,
                kernels: str = "auto") -> tuple[int, str, list[str]]:
    """``uppaal verify``: (exit code, stdout, stderr lines).  0 every query answered, 2 a query is not
    supported (one line each on stderr), 3 a limit or Ctrl-C left a verdict inconclusive.  The time limit
    counts from ``started`` (the command's start, a ``time.perf_counter()`` time; default: now) and covers
    building the network, exploring and every query.  ``kernels``: ``auto`` (the model's stateless
    functions run as numba kernels once their generated Python has cost a CPU budget, or at once where
    their machine code is cached), ``now`` (from the first call: compiled now if not cached), ``off``
    (generated Python only)."""
    from ...query.model import results_to_json_lines

    if state_budget is not None and state_budget < 1:
        raise InputError(f"--state-budget must be at least 1 (got {state_budget})")
    if time_limit is not None and not 0 < time_limit < math.inf:
        raise InputError(f"--time-limit must be a positive number of seconds (got {time_limit})")
    model = Path(model)
    if not model.is_file():
        raise InputError(f"cannot read model {model}: {'not a file' if model.exists() else 'not found'}")
    if queries is not None and not Path(queries).is_file():
        raise InputError(f"cannot read queries {queries}: {'not a file' if Path(queries).exists() else 'not found'}")
    if kernels not in ("auto", "now", "off"):
        raise InputError(f"--kernels must be auto, now or off (got {kernels})")
    qs = read_queries(queries, texts) if queries is not None or texts else None
    started = time.perf_counter() if started is None else started
    net = build_network(model, native=kernels != "off", native_budget=0 if kernels == "now" else None)
    v = Verifier(model, G.Limits(state_budget, time_limit,
                                 None if time_limit is None else started + float(time_limit)), network=net,
                 seed=seed)
    if qs is None:
        qs = model_queries(v.net)
        if not qs:
            raise InputError(f"{model}: no queries given (QUERIES.q or -q) and the model has none")
    results = v.run(qs)
    err = [f"error: {r.notes[0]}" for r in results if r.verdict == "unsupported" and r.notes]
    out = results_to_json_lines(results) if as_json else format_verifyta(results, qs, v.cpu)
    code = 2 if err else (3 if any(r.verdict == INCONCLUSIVE for r in results) else 0)
    return code, out, err
