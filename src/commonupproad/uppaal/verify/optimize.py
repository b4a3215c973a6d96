"""``minE / maxE (cost) [<=T] : <> goal [under S]`` by exact dynamic programming on the explored game.

The cost is either a ``hybrid clock`` (its rate ``c' == e`` of the current locations, integrated over each
delay of one time unit, plus what edges add to it) or any state expression (its value when the run
ends).  A run ends at the goal or at time ``T``.  The controller picks its best move; the environment's
edges are taken uniformly at random (UPPAAL Stratego's uniform choice); where both can move, the
controller's best move is one more outcome of that uniform choice.  The optimum is over the full state
(UPPAAL learns a strategy over the observed variables of ``{..}->{..}``, so its value is an estimate of
a possibly worse strategy).
"""
from __future__ import annotations

import math
import sys

from ...engine.deadline import Ticker
from ...errors import InputError
from ..lang import formula as A
from ..lang.ast import dotted
from .queries import Strategy


def compile_optimize(net, f: A.Optimize, pc) -> dict:
    out = {"minimize": f.minimize, "goal": pc.compile(f.goal)}
    code, _ = pc.expr(f.bound)
    if "_S" in code:
        pc.fail("the time bound of minE/maxE must be a constant")
    T = eval(code, dict(pc.ns))
    if T != int(T) or T < 0:
        pc.fail(f"the time bound {T} of minE/maxE must be a non-negative integer")
    out["T"] = int(T)
    obj = f.objective
    key, sym = _hybrid(net, obj)
    if sym is None:
        out["kind"], out["objective"] = "terminal", pc.compile(obj)
        return out
    if net.cost is not None and net.cost[0] != sym.py:
        pc.fail("only one hybrid-clock cost can be optimised per run (explore again for another)")
    rates = {}
    for pi, p in enumerate(net.processes):
        for li, loc in enumerate(p.locations):
            entry = loc.rates.get(key)
            if entry is not None:
                rates[(pi, li)] = net.builder.compile_rate(entry)
    net.cost = (sym.py, rates)
    out["kind"] = "accumulated"
    return out


def _hybrid(net, e):
    """(query name, symbol) of a top-level hybrid clock, else (None, None)."""
    text = dotted(e)
    if text is None or text.count(".") > 1:
        return None, None
    parts = text.split(".")
    proc = next((p for p in net.processes if p.name == parts[0]), None)
    if proc is not None and len(parts) == 2:
        sym = proc.scope.names.get(parts[1])
    elif len(parts) == 1:
        sym = net.global_scope.lookup(parts[0])
    else:
        return None, None
    if sym is None or sym.kind != "gvar" or sym.t.kind != "clock" or not sym.t.hybrid:
        return None, None
    return ".".join(parts), sym


class _Refuse(Exception):
    pass


def optimize(verifier, vq, succ_restricted):
    g = verifier.graph
    q = vq.query
    c = vq.compiled
    if not g.complete:
        return "inconclusive", {}
    if c["kind"] == "accumulated" and g.costs is None:
        if verifier.net.cost is None:
            raise InputError(f"{vq.where}: the graph was explored without the cost clock")
        g.costs = verifier.net.cost_changes_of(g.states, g.succ, Ticker(getattr(verifier, "deadline", None),
                                                                        "following the cost clock"), g.raw)
        g.raw = None
    strategy = verifier._strategy(q.under)
    goal = [bool(c["goal"](s)) for s in g.states]
    terminal = None
    if c["kind"] == "terminal":
        terminal = [float(c["objective"](s)) for s in g.states]
    minimize = c["minimize"]
    memo: dict = {}
    best: dict = {}
    on_stack: set = set()
    costs = g.costs
    succ = g.succ

    def end_value(i):
        return 0.0 if terminal is None else terminal[i]

    ticker = Ticker(getattr(verifier, "deadline", None), "the minE/maxE dynamic programme")

    def val(i, r, fresh):
        key = (i, r, fresh)
        v = memo.get(key)
        if v is not None:
            return v
        ticker.tick()
        if goal[i] or r == 0:
            memo[key] = v = end_value(i)
            return v
        if key in on_stack:
            raise _Refuse(f"{vq.where}: a zero-time cycle: the expected cost is not defined by a finite DP")
        on_stack.add(key)
        allowed = None if strategy is None else strategy.get(i, set())
        ctrl, env = [], []
        for k, (j, cflag) in enumerate(succ[i]):
            if cflag and allowed is not None and k not in allowed:
                continue
            step, nr, nfresh = 0.0, r, False
            if terminal is None:
                kind, amount = costs[i][k]
                if kind == "d":
                    step, nr = amount, r - 1
                elif kind == "+":
                    step, nfresh = amount, fresh and amount == 0.0
                elif kind == "=" and fresh:
                    step = amount
                elif kind == "=":
                    raise _Refuse(f"{vq.where}: the cost clock is reset after it has grown: its final value is "
                                  "not an additive cost")
                else:
                    raise _Refuse(f"{vq.where}: an edge changes the cost clock in a way that is not additive")
            elif k == g.delay[i]:
                nr = r - 1
            value = step + val(j, nr, nfresh)
            (ctrl if cflag else env).append((value, k))
        on_stack.discard(key)
        if not ctrl and not env:
            v = end_value(i)
        elif ctrl:
            pick = min if minimize else max
            bv = pick(x for x, _ in ctrl)
            best.setdefault(i, {k for x, k in ctrl if x == bv})
            v = (bv + sum(x for x, _ in env)) / (1 + len(env))
        else:
            v = sum(x for x, _ in env) / len(env)
        memo[key] = v
        return v

    old = sys.getrecursionlimit()
    sys.setrecursionlimit(max(old, 200000))
    try:
        value = val(0, c["T"], True)
    except _Refuse as e:
        raise InputError(str(e)) from None
    except RecursionError:
        raise InputError(f"{vq.where}: the DP is too deep") from None
    finally:
        sys.setrecursionlimit(old)
    extra = {"value": value, "notes": [
        f"exact DP on the explored game: {'minimum' if minimize else 'maximum'} expected "
        f"{'accumulated' if terminal is None else 'final'} cost {value:.6g} over {len(memo)} (state, time) pairs"]}
    if q.name:
        moves = {i: best.get(i, {k for k, (j, cf) in enumerate(succ[i]) if cf}) for i in range(len(g))}
        verifier.strategies[q.name] = Strategy(q.name, moves, "optimal")
        extra["strategy"] = q.name
    if math.isnan(value):
        return "inconclusive", extra
    return "satisfied", extra
