"""Exhaustive, hash-deduplicated exploration of a network's digitised state space, and the fixpoints
that answer path formulas and timed games on it."""
from __future__ import annotations

import gc
import time
from collections import deque
from collections.abc import Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Callable, Optional

from ..._signals import INTERRUPTS, is_interrupt
from ...engine.deadline import Deadline, Ticker
from ...errors import NotFoundError
from .effects import learning
from .network import Network


@contextmanager
def collector_paused():
    """Python's cyclic garbage collector off while a query is answered.  The searches, the exploration
    and the fixpoints allocate millions of lists and tuples that hold no reference cycles (reference
    counting frees them); the collector would only traverse them, and every object of the compiled
    model with them, again and again.  It is switched back on (if it was on) afterwards."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


@dataclass
class Limits:
    max_states: Optional[int] = None
    time_limit: Optional[float] = None  # seconds
    #: ``time.perf_counter()`` time at which everything stops (a command's start plus its time limit)
    deadline: Optional[float] = None

    def until(self, start: float) -> Optional[Deadline]:
        """The deadline of work starting at ``start`` (None: no time limit)."""
        if self.time_limit is None and self.deadline is None:
            return None
        at = min(start + self.time_limit if self.time_limit is not None else float("inf"),
                 self.deadline if self.deadline is not None else float("inf"))
        return Deadline(at, self.time_limit if self.time_limit is not None else at - start)


@dataclass
class Graph:
    """States (tuples) by index; ``succ[i]`` is a list of ``(j, controllable)`` (a delay is
    controllable: the controller chooses to wait).  ``complete`` is False when a limit stopped the
    exploration (the graph is then a prefix and verdicts are inconclusive)."""

    network: Network
    states: list = field(default_factory=list)
    index: dict = field(default_factory=dict)
    succ: list = field(default_factory=list)
    complete: bool = True
    stopped: str = ""  # why the exploration stopped early
    seconds: float = 0.0
    transitions: int = 0
    costs: Optional[list] = None  # per state, per successor: ('+', c) / ('=', c) of the cost clock
    #: per state, the successor list the network gave (with each move), kept when the network has a cost
    #: clock that the exploration did not follow (a minE/maxE query works its changes out from them)
    raw: Optional[list] = None
    delay: list = field(default_factory=list)  # per state: the position of the delay successor, or -1

    def __len__(self) -> int:
        return len(self.states)

    def predecessors(self) -> list:
        pred = [[] for _ in self.states]
        for i, out in enumerate(self.succ):
            for j, c in out:
                pred[j].append((i, c))
        return pred


class SuccessorCache:
    """Successors by state, shared by the on-the-fly searches and the full exploration."""

    def __init__(self, net: Network):
        self.net = net
        self.table: dict = {}

    def __call__(self, state: tuple) -> list:
        """``(next state, controllable, move, cost change)`` per successor (``move`` None: the delay)."""
        r = self.table.get(state)
        if r is None:
            r = self.table[state] = self.net.successors(state)
        return r


def search_reach(net: Network, target: Callable, limits: Limits, cache: SuccessorCache) -> tuple:
    """E<> target on the fly (breadth first): (True / False / None when a limit stopped it, states seen,
    why it stopped).  Moves learn no new effects meanwhile (see .effects)."""
    with learning(False):
        return _search_reach(net, target, limits, cache)


def _search_reach(net: Network, target: Callable, limits: Limits, cache: SuccessorCache) -> tuple:
    deadline = limits.until(time.perf_counter())
    init = net.initial
    if target(init):
        return True, 1, ""
    seen = {init}
    queue = deque([init])
    n = 0
    try:
        while queue:
            s = queue.popleft()
            n += 1
            for nxt, _c, _d, _k in cache(s):
                if nxt not in seen:
                    if target(nxt):
                        return True, len(seen) + 1, ""
                    if limits.max_states is not None and len(seen) >= limits.max_states:
                        return None, len(seen), f"state budget {limits.max_states} reached"
                    seen.add(nxt)
                    queue.append(nxt)
            if deadline is not None and deadline.expired():
                return None, len(seen), f"time limit {deadline.seconds:g} s reached"
    except INTERRUPTS as interrupt:
        if not is_interrupt(interrupt):
            raise
        return None, len(seen), "interrupted"
    return False, len(seen), ""


def search_globally(net: Network, p: Callable, limits: Limits, cache: SuccessorCache) -> tuple:
    """E[] p on the fly (depth first): a p-path to a deadlock or back onto itself.  (True / False / None,
    states seen, why it stopped).  Moves learn no new effects meanwhile (see .effects)."""
    with learning(False):
        return _search_globally(net, p, limits, cache)


def _search_globally(net: Network, p: Callable, limits: Limits, cache: SuccessorCache) -> tuple:
    deadline = limits.until(time.perf_counter())
    init = net.initial
    if not p(init):
        return False, 1, ""
    seen = {init}
    on_stack = {init}
    stack = [(init, iter(cache(init)))]
    if not cache(init):
        return True, 1, ""
    n = 0
    try:
        while stack:
            s, it = stack[-1]
            advanced = False
            for nxt, _c, _d, _k in it:
                if nxt in on_stack:
                    return True, len(seen), ""
                if nxt in seen or not p(nxt):
                    seen.add(nxt)
                    continue
                if limits.max_states is not None and len(seen) >= limits.max_states:
                    return None, len(seen), f"state budget {limits.max_states} reached"
                seen.add(nxt)
                out = cache(nxt)
                if not out:
                    return True, len(seen), ""  # a deadlock where p holds ends a maximal path
                on_stack.add(nxt)
                stack.append((nxt, iter(out)))
                advanced = True
                break
            if not advanced:
                stack.pop()
                on_stack.discard(s)
            n += 1
            if deadline is not None and deadline.expired():
                return None, len(seen), f"time limit {deadline.seconds:g} s reached"
    except INTERRUPTS as interrupt:
        if not is_interrupt(interrupt):
            raise
        return None, len(seen), "interrupted"
    return False, len(seen), ""


def explore(net: Network, limits: Limits = Limits(), progress: Optional[Callable] = None,
            cache: Optional[SuccessorCache] = None) -> Graph:
    """Breadth-first exploration from the initial state (stops at ``limits``; Ctrl-C stops it too).
    Successors already in ``cache`` (of an on-the-fly search) are taken from it, and taken out: the
    graph holds them afterwards."""
    table = cache.table if cache is not None else {}
    successors = net.successors
    g = Graph(net)
    t0 = time.perf_counter()
    init = net.initial
    g.states.append(init)
    g.index[init] = 0
    queue = deque([0])
    states, index, succ, delays = g.states, g.index, g.succ, g.delay
    costs = g.costs = [] if net.cost is not None and net.with_cost else None
    raw = g.raw = [] if net.cost is not None and not net.with_cost else None
    budget = limits.max_states
    until = limits.until(t0)
    deadline = None if until is None else until.at
    transitions = 0
    pop, append, new_index = queue.popleft, queue.append, index.setdefault
    try:
        while queue:
            i = pop()
            s = states[i]
            r = table.pop(s, None) if table else None
            if r is None:
                r = successors(s)
            out = []
            dpos = -1
            for nxt, ctrl, move, _ in r:
                if move is None:
                    dpos = len(out)
                n = len(states)
                j = new_index(nxt, n)
                if j == n:
                    if budget is not None and n >= budget:
                        del index[nxt]
                        g.complete, g.stopped = False, f"state budget {budget} reached"
                        raise _Stop
                    states.append(nxt)
                    append(j)
                out.append((j, ctrl))
            succ.append(out)
            delays.append(dpos)
            if costs is not None:
                costs.append([cst for _, _, _, cst in r])
            elif raw is not None:
                raw.append(r)
            transitions += len(out)
            if deadline is not None and time.perf_counter() > deadline:
                g.complete, g.stopped = False, f"time limit {until.seconds:g} s reached"
                raise _Stop
            if progress is not None and (i & 1023) == 0:
                progress(len(states))
    except _Stop:
        pass
    except INTERRUPTS as interrupt:
        if not is_interrupt(interrupt):
            raise
        g.complete, g.stopped = False, "interrupted"
    g.transitions = transitions
    while len(succ) < len(states):
        succ.append([])  # unexpanded states (only when incomplete)
        g.delay.append(-1)
        if costs is not None:
            costs.append([])
        elif raw is not None:
            raw.append([])
    g.seconds = time.perf_counter() - t0
    return g


class _Stop(Exception):
    pass


# ============================================================================ fixpoints
def restrict(g: Graph, strategy: Optional[dict]) -> list:
    """Successor lists with the controller's moves limited to ``strategy`` (state -> set of allowed
    successor positions); states outside its domain keep no controllable move."""
    if strategy is None:
        return g.succ
    out = []
    for i, edges in enumerate(g.succ):
        allowed = strategy.get(i)
        out.append([(j, c) for k, (j, c) in enumerate(edges) if not c or (allowed is not None and k in allowed)])
    return out


def _preds(succ: list, ticker: Optional[Ticker] = None) -> list:
    pred = [[] for _ in succ]
    for i, out in enumerate(succ):
        if ticker is not None:
            ticker.tick()
        for j, c in out:
            pred[j].append((i, c))
    return pred


# Every fixpoint takes a ``deadline`` (engine.deadline.Deadline), consulted every few hundred states of its
# work list: past it, TimeLimitReached is raised.
def reach(succ: list, target: list, deadline: Optional[Deadline] = None) -> list:
    """E<> target / E[ . U target ] with p = everything: states that can reach a target state."""
    return until_exists(succ, [True] * len(succ), target, deadline)


def until_exists(succ: list, p: list, q: list, deadline: Optional[Deadline] = None) -> list:
    """E[ p U q ]."""
    n = len(succ)
    win = list(q)
    ticker = Ticker(deadline, "the E[ U ] / E<> fixpoint")
    pred = _preds(succ, ticker)
    work = [i for i in range(n) if win[i]]
    while work:
        ticker.tick()
        j = work.pop()
        for i, _ in pred[j]:
            if not win[i] and p[i]:
                win[i] = True
                work.append(i)
    return win


def globally_exists(succ: list, p: list, deadline: Optional[Deadline] = None) -> list:
    """E[] p: a maximal path (infinite, or ending in a deadlock) along which p always holds."""
    n = len(succ)
    alive = list(p)
    cnt = [0] * n
    ticker = Ticker(deadline, "the E[] / A<> fixpoint")
    for i in range(n):
        ticker.tick()
        if alive[i]:
            cnt[i] = sum(1 for j, _ in succ[i] if alive[j])
    pred = _preds(succ, ticker)
    work = [i for i in range(n) if alive[i] and succ[i] and cnt[i] == 0]
    for i in work:
        alive[i] = False
    while work:
        ticker.tick()
        j = work.pop()
        for i, _ in pred[j]:
            if alive[i]:
                cnt[i] -= 1
                if cnt[i] == 0:
                    alive[i] = False
                    work.append(i)
    return alive


def until_all(succ: list, p: list, q: list, deadline: Optional[Deadline] = None) -> list:
    """A[ p U q ]: every maximal path reaches q through p (a deadlock before q fails)."""
    n = len(succ)
    win = list(q)
    missing = [len(succ[i]) for i in range(n)]
    ticker = Ticker(deadline, "the A[ U ] fixpoint")
    pred = _preds(succ, ticker)
    work = [i for i in range(n) if win[i]]
    while work:
        ticker.tick()
        j = work.pop()
        for i, _ in pred[j]:
            if not win[i]:
                missing[i] -= 1
                if missing[i] == 0 and p[i] and succ[i]:
                    win[i] = True
                    work.append(i)
    return win


def safety_game(succ: list, p: list, deadline: Optional[Deadline] = None) -> tuple[list, "SafetyMoves"]:
    """control: A[] p.  Returns (winning, strategy): a state wins when p holds, every uncontrollable
    successor wins, and some controllable move (an edge or waiting) wins or there is none.  The
    strategy is the most permissive one: every controllable move to a winning state."""
    n = len(succ)
    lose = [not x for x in p]
    nctrl = [0] * n
    ticker = Ticker(deadline, "the control: A[] fixpoint")
    pred = [[] for _ in succ]
    for i, out in enumerate(succ):  # the predecessors and the controllable moves, in one pass
        ticker.tick()
        k = 0
        for j, c in out:
            pred[j].append((i, c))
            if c:
                k += 1
        nctrl[i] = k
    work = [i for i in range(n) if lose[i]]
    while work:
        ticker.tick()
        j = work.pop()
        for i, c in pred[j]:
            if lose[i]:
                continue
            if not c:
                lose[i] = True
                work.append(i)
            else:
                nctrl[i] -= 1
                if nctrl[i] == 0:
                    lose[i] = True
                    work.append(i)
    win = [not x for x in lose]
    return win, SafetyMoves(succ, win)


class SafetyMoves(Mapping):
    """The most permissive winning strategy of a safety game, as a mapping: winning state -> the
    positions of its controllable moves to winning states.  The winning set and the graph determine
    it; each state's set is formed when it is first asked for."""

    __slots__ = ("succ", "win", "_sets")

    def __init__(self, succ: list, win: list):
        self.succ, self.win, self._sets = succ, win, {}

    def __getitem__(self, i):
        r = self._sets.get(i)
        if r is None:
            if type(i) is not int or not 0 <= i < len(self.win) or not self.win[i]:
                raise NotFoundError(i)
            win = self.win
            r = self._sets[i] = {k for k, (j, c) in enumerate(self.succ[i]) if c and win[j]}
        return r

    def __iter__(self):
        return (i for i, w in enumerate(self.win) if w)

    def __len__(self) -> int:
        return sum(self.win)


def reach_game(succ: list, p: list, q: list, deadline: Optional[Deadline] = None) -> tuple[list, dict]:
    """control: A[ p U q ] (A<> q with p = true).  A state wins when q holds, or p holds, every
    uncontrollable successor wins and the controller has a winning move (or no move at all while the
    environment must move).  The strategy moves to states of a smaller attractor rank (no loops)."""
    n = len(succ)
    win = list(q)
    rank = [0 if q[i] else -1 for i in range(n)]
    unc_out = [0] * n
    nctrl = [0] * n
    for i in range(n):
        for j, c in succ[i]:
            if c:
                nctrl[i] += 1
            else:
                unc_out[i] += 1
    nunc = list(unc_out)
    good = [0] * n
    ticker = Ticker(deadline, "the control: A<> fixpoint")
    pred = _preds(succ, ticker)
    frontier = [i for i in range(n) if win[i]]
    r = 0
    while frontier:
        r += 1
        nxt = []
        for j in frontier:
            ticker.tick()
            for i, c in pred[j]:
                if win[i]:
                    continue
                if c:
                    good[i] += 1
                else:
                    unc_out[i] -= 1
        for j in frontier:
            for i, _ in pred[j]:
                if not win[i] and p[i] and unc_out[i] == 0 and (good[i] > 0 or (nctrl[i] == 0 and nunc[i] > 0)):
                    win[i] = True
                    rank[i] = r
                    nxt.append(i)
        frontier = nxt
    strategy = {}
    for i in range(n):
        if win[i] and not q[i]:
            strategy[i] = {k for k, (j, c) in enumerate(succ[i]) if c and win[j] and rank[j] < rank[i]}
        elif win[i]:
            strategy[i] = {k for k, (j, c) in enumerate(succ[i]) if c}
    return win, strategy
