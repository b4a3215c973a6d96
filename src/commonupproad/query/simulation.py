"""``simulate [<=T; N] {exprs} [under S]`` on the engine: sampled runs and the expressions' values.

The runs come from :func:`commonupproad.engine.simulate.simulate` (uniform choice among the actions the
guards or the strategy permit, uniform opponent moves; a run ends at the goal, a crash, a deadlock or
after ``T`` periods).  The bound ``T`` counts periods (the exported model's time unit).  Each expression
is evaluated with the query expression compiler on the run's stored state at every period boundary
``0..length``; ``D`` is the paper's accumulated cost (the distance to the goal times the period, summed
over the periods; 0 once in the goal) and ``reward = -D``.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..engine.fixpoint import SATISFIED
from ..errors import InputError
from ..uppaal.lang import formula as A
from .errors import UnsupportedQuery
from .expressions import compile_expression, unparse


def run_simulate(model, q: A.Query, f: A.Simulate, under):
    """Answer a simulate query on ``model`` (a query.Model) under an optional strategy."""
    try:
        from ..engine.simulate import simulate
    except ImportError:  # pragma: no cover - the engine ships it
        raise UnsupportedQuery("simulate needs commonupproad.engine.simulate, which is not installed") from None
    from .model import QueryResult

    game = model.game
    bound = compile_expression(f.bound, game).value()
    if not math.isfinite(bound) or bound != int(bound):
        raise InputError(f"simulate bound {bound:g} must be a whole number of periods")
    steps = int(bound)
    if not 0 <= steps <= game.horizon:
        raise InputError(f"simulate bound {steps} is outside 0..{game.horizon} (the game's horizon)")
    if f.runs < 1:
        raise InputError(f"simulate needs at least one run, got {f.runs}")
    deadline = getattr(model, "deadline", None)
    sim = simulate(game, strategy=under, runs=f.runs, steps=steps, seed=model.seed, deadline=deadline)
    accumulated = _accumulated_distance(game, sim)
    extra = {"D": lambda env: accumulated[:, env.t], "reward": lambda env: -accumulated[:, env.t],
             "cost": lambda env: accumulated[:, env.t]}
    texts = [unparse(e) for e in f.expressions]
    compiled = [compile_expression(e, game, text, extra) for e, text in zip(f.expressions, texts)]
    n, t1 = sim.states.shape[0], sim.states.shape[1]
    values = np.full((len(compiled), n, t1), np.nan)
    alive = np.arange(t1)[None, :] <= sim.length[:, None]  # (N, T+1)
    for j in range(t1):
        if deadline is not None:
            deadline.check("simulate", j)
        for k, c in enumerate(compiled):  # (a run's states after its end do not count)
            values[k, :, j] = np.asarray(c(sim.states[:, j], j, live=alive[:, j]), dtype=float)
    values[:, ~alive] = np.nan
    trace = {
        "expressions": texts,
        "time": np.arange(t1) * float(game.period),  # seconds of game times 0..T
        "periods": np.arange(t1),
        "values": values,  # (E, N, T+1); NaN after a run's end
        "length": sim.length,
        "unsafe": sim.unsafe,
        "goal": sim.goal,
        "deadlock": sim.deadlock,
        "actions": sim.actions,
        "text": simulation_text(texts, values, sim.length),
    }
    crashed = int(sim.violated.sum())
    reached = int(sim.goal.any(axis=1).sum())
    notes = (f"{n} run(s) of at most {steps} period(s): {reached} reached the goal, {crashed} crashed, "
             f"{int(sim.deadlock.sum())} deadlocked",)
    states = model._graph.stats.states if model._graph is not None else 0
    return QueryResult(q.text, SATISFIED, 0.0, states, notes=notes, trace=trace)


def run_estimate(model, q: A.Query, f: A.Estimate, under):
    """``E[<=T; N] (max: expr)``: the mean over N sampled runs of the max (min) of ``expr`` along each run.

    The runs are those of ``simulate`` (same seed); ``value`` is the mean, the notes give a 95% confidence
    interval (normal approximation, as verifyta prints ``mean +/- half-width``).
    """
    sim_q = A.Simulate(f.bound, f.runs, (f.expr,))
    res = run_simulate(model, q, sim_q, under)
    values = res.trace["values"][0]  # (N, T+1), NaN after each run's end
    per_run = np.nanmax(values, axis=1) if f.aggregate == "max" else np.nanmin(values, axis=1)
    mean = float(per_run.mean())
    half = 1.96 * float(per_run.std(ddof=1)) / math.sqrt(len(per_run)) if len(per_run) > 1 else math.inf
    notes = (f"{f.aggregate} of {unparse(f.expr)} over {len(per_run)} run(s): {mean:.6g} +/- {half:.3g} (95% CI)",)
    trace = dict(res.trace, per_run=per_run)
    return dataclasses.replace(res, value=mean, notes=notes + res.notes, trace=trace)


def _accumulated_distance(game, sim) -> np.ndarray:
    """(N, T+1) the paper's D along each run: sum of distance-to-goal x period, 0 per period once at the goal."""
    n, t1, _ = sim.states.shape
    out = np.zeros((n, t1))
    for j in range(1, t1):
        step = np.asarray(game.distance_to_goal(sim.states[:, j]), dtype=float) * game.period
        step[sim.goal[:, j]] = 0.0
        step[j > sim.length] = 0.0
        out[:, j] = out[:, j - 1] + step
    return out


def simulation_text(names: list[str], values: np.ndarray, length: np.ndarray) -> str:
    """verifyta's simulate output: ``expr:`` then ``[i]: (t,v) (t,v) ...`` per run (t in periods)."""
    lines = []
    for k, name in enumerate(names):
        lines.append(f"{name}:")
        for i in range(values.shape[1]):
            pts = " ".join(f"({t},{_fmt(values[k, i, t])})" for t in range(int(length[i]) + 1))
            lines.append(f"[{i}]: {pts}")
    return "\n".join(lines) + "\n"


def _fmt(v: float) -> str:
    return str(int(v)) if float(v).is_integer() else f"{v:.6g}"
