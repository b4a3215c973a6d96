"""``simulate [<=T; N] {e1, e2, ...}`` on a network: N random runs over digitised time, as UPPAAL's
simulator chooses (uniformly over the delays the invariants allow, then uniformly over the edges enabled
after that delay).

A run starts in the initial state at time 0.  Each step delays ``d`` time units, ``d`` uniform in
``0 .. dmax`` where ``dmax`` is the longest delay the invariants (and urgent or committed locations) allow
without passing ``T``, then takes one of the discrete moves enabled at ``t + d`` (every edge, handshake
pair and broadcast combination counts once), uniformly; when none is enabled the run waits on from there.
A run ends when it cannot move any more (a deadlock or a time-lock), at time ``T`` when nothing is enabled,
or after ``MAX_STEPS`` discrete moves (a Zeno loop).  Clocks count up to ``T`` during the runs (the
digitisation's ceiling is raised), so clock values are exact at integer times.

Each expression's trace is a step function written as verifyta writes it: ``(time, value)`` points where it
changes, a point before and after a discrete jump, and the run's last time.  Values are taken at integer
times: a value that changes during a delay (a clock, or a comparison with a clock) is sampled at each
time unit.  One ``hybrid clock`` per query may be simulated: it is not part of the state, so it is
integrated along the run as ``minE``/``maxE`` integrate their cost (``Network.cost``): its rate ``x' == e``
in the current locations (1 where none is given) over each delay of one unit, evaluated at the unit's
start, plus what the edges add to it or set it to; it starts at 0.

``simulate ... under S`` runs on the explored graph instead (:func:`simulate_graph`): the strategy limits
the controller's moves (its edges and waiting), the environment keeps all of its own.
"""
from __future__ import annotations

import random
from dataclasses import dataclass

from ...engine.deadline import Ticker

#: discrete moves after which a run is cut (a run that never lets time pass)
MAX_STEPS = 100_000


@dataclass(frozen=True)
class SimulationRun:
    """One run: per expression, its (time, value) points; how the run ended; its discrete moves."""

    points: tuple  # per expression: ((t, v), ...)
    end: float
    ended: str  # "bound", "deadlock", "zeno"
    moves: int


def _value(v):
    if isinstance(v, bool):
        return int(v)
    if isinstance(v, float) and v.is_integer() and abs(v) < 2 ** 53:
        return int(v)
    return v


class _Trace:
    """The points of one expression along one run (flat stretches kept as two points)."""

    def __init__(self, v):
        self.pts = [(0, v)]
        self.pending = None  # latest time the last value was seen again, not yet written

    def see(self, t, v) -> None:
        last_t, last_v = self.pts[-1]
        if v == last_v:
            self.pending = t
            return
        if self.pending is not None and self.pending > last_t:
            self.pts.append((self.pending, last_v))
        self.pts.append((t, v))
        self.pending = None

    def jump(self, t, old, new) -> None:
        """A discrete change at time t: (t, old) then (t, new)."""
        last_t, last_v = self.pts[-1]
        if new == old:
            self.see(t, new)
            return
        if last_t != t or last_v != old:
            self.pts.append((t, old))
        self.pts.append((t, new))
        self.pending = None

    def close(self, t) -> tuple:
        last_t, last_v = self.pts[-1]
        if t > last_t:
            self.pts.append((t, last_v))
        return tuple(self.pts)


def simulate_network(net, fns, bound: int, runs: int, seed: int = 0, deadline=None, cost=None) -> list:
    """``runs`` random runs of ``net`` up to time ``bound`` with the values of ``fns`` along them: functions
    of the state tuple, or ``None`` for the hybrid clock ``cost`` (``(python name, rate functions per
    (process, location))``, as ``Network.cost``), integrated along the run."""
    rng = random.Random(seed)
    saved, saved_cost = net.clock_bound, net.cost
    if bound > saved:
        net.set_clock_bound(bound)
    if cost is not None:
        net.cost = cost
    ticker = Ticker(deadline, "simulating the network")

    def moves(state):
        return [(nxt, move is None, cst) for nxt, _, move, cst in net.successors(state)]

    try:
        return [_run(net.initial, moves, lambda s: s, fns, bound, rng, ticker) for _ in range(runs)]
    finally:
        net.cost = saved_cost
        if net.clock_bound != saved:
            net.set_clock_bound(saved)


def simulate_graph(graph, strategy: dict, fns, bound: int, runs: int, seed: int = 0, deadline=None) -> list:
    """The runs of :func:`simulate_network` on an explored graph under a strategy (state index -> allowed
    successor positions): the controller's moves (edges and waiting) are limited to the strategy, the
    environment's are all kept; the choice among what is left is the same.  Clocks are the graph's,
    counted up to its ceiling."""
    rng = random.Random(seed)
    ticker = Ticker(deadline, "simulating the network under a strategy")
    succ, delay, states, costs = graph.succ, graph.delay, graph.states, graph.costs

    def moves(i):
        allowed = strategy.get(i, ())
        return [(j, k == delay[i], costs[i][k] if costs is not None else None)
                for k, (j, c) in enumerate(succ[i]) if not c or k in allowed]

    return [_run(0, moves, states.__getitem__, fns, bound, rng, ticker) for _ in range(runs)]


def _values(fns, state, hybrid: float) -> list:
    return [_value(hybrid if f is None else f(state)) for f in fns]


def _integrate(hybrid: float, cst) -> float:
    """The hybrid clock after one successor: ('d', rate) a delay of one unit, ('+', c) / ('=', c) an edge."""
    if cst is None:
        return hybrid
    kind, c = cst
    if kind == "d" or kind == "+":
        return hybrid + c
    if kind == "=":
        return c
    return float("nan")


def _run(start, moves_of, state_of, fns, bound: int, rng: random.Random, ticker: Ticker) -> SimulationRun:
    """One run from ``start``: ``moves_of(key)`` lists ``(next key, is a delay of one unit, cost effect)``,
    ``state_of(key)`` is the state tuple the expressions read."""
    key = start
    t = 0
    hybrid = 0.0
    values = _values(fns, state_of(key), hybrid)
    traces = [_Trace(v) for v in values]
    moves = 0
    succ = moves_of(key)
    while True:
        ticker.tick()
        # the delays allowed up to the bound: chain[d] = (key, moves, hybrid clock) after d units
        chain = [(key, succ, hybrid)]
        while t + len(chain) - 1 < bound:
            ticker.tick()
            delay = next((m for m in chain[-1][1] if m[1]), None)
            if delay is None:
                break
            chain.append((delay[0], moves_of(delay[0]), _integrate(chain[-1][2], delay[2])))
        dmax = len(chain) - 1
        d = rng.randint(0, dmax) if dmax else 0
        for k in range(1, d + 1):
            vals = _values(fns, state_of(chain[k][0]), chain[k][2])
            for tr, v in zip(traces, vals):
                tr.see(t + k, v)
            values = vals
        key, succ, hybrid = chain[d]
        t += d
        edges = [m for m in succ if not m[1]]
        if not edges:
            if dmax == 0:  # nothing can happen any more (or the bound is reached)
                return SimulationRun(tuple(tr.close(t) for tr in traces), t,
                                     "bound" if t >= bound else "deadlock", moves)
            continue
        key, _, cst = rng.choice(edges)
        hybrid = _integrate(hybrid, cst)
        moves += 1
        vals = _values(fns, state_of(key), hybrid)
        for tr, old, new in zip(traces, values, vals):
            tr.jump(t, old, new)
        values = vals
        if moves >= MAX_STEPS:
            return SimulationRun(tuple(tr.close(t) for tr in traces), t, "zeno", moves)
        succ = moves_of(key)


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def traces_text(texts, runs: list) -> str:
    """verifyta's simulate output: ``expr:`` then ``[i]: (t,v) (t,v) ...`` per run."""
    lines = []
    for k, text in enumerate(texts):
        lines.append(f"{text}:")
        for i, r in enumerate(runs):
            lines.append(f"[{i}]: " + " ".join(f"({_fmt(tt)},{_fmt(v)})" for tt, v in r.points[k]))
    return "\n".join(lines) + "\n"
