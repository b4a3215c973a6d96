"""The game's counterexample when no strategy is safe: the time step by which every action sequence is defeated,
and the obstacle (or the road edge) that defeats the sequences that last longest.

On a completely explored game whose root loses, a backward pass over the layers gives every state the number
of periods the controller can guarantee to stay safe against the opponents' worst moves (``survival``); a
transition that reaches the goal safely (when the goal counts) or a winning terminal state never ends.  Played
from the root -- the controller keeping the largest survival, the opponents the smallest --, the run reaches a
*frontier*: states from which every allowed action has a move that is unsafe within the period (or terminal
states that do not win, e.g. no fail-safe manoeuvre is safe from them).  At the frontier the period is replayed
sub-step by sub-step (:meth:`TimedGame.successors` with ``first_unsafe``) and the latest first violation over
the frontier's (state, action) pairs is the counterexample's time step: no action sequence stays safe beyond it
(with replayed obstacles this is exact; with nondeterministic opponents the step within the last period is the
latest over the frontier states the worst moves reach).  Its obstacles are named by testing the violating
rectangle -- or, in continuous time, the swept area of that sub-step -- against each obstacle piece alone with
the game's own kernels (for up to ``NAMED_PAIRS`` of the longest-lasting pairs; with the circle collision
models, the nearest occupancy).
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from .explore import UNSAFE, GameGraph

#: survival of a winning state or transition (periods)
_WIN = np.iinfo(np.int64).max // 4


@dataclass(frozen=True)
class Counterexample:
    """No action sequence stays safe beyond ``time_step``: those that last longest are defeated there."""

    time_step: int
    defeated_by: tuple[str, ...]  # "obstacle 5", "static obstacle 2", "opponent 7", "the road edge", ...
    obstacle_ids: tuple[int, ...]
    offroad: bool  # the road edge defeats some of the longest-lasting sequences
    between_time_steps: bool  # continuous time: the violation lies between time_step - 1 and time_step
    actions: tuple[str, ...]  # one longest-lasting action sequence from the root, its last action defeated
    sequences: int  # (state, action) pairs of the frontier defeated at ``time_step``
    layer: int  # the frontier's layer (periods from the root)
    terminal: bool  # the frontier is the horizon's terminal states (defeated by ``terminal_defeat``)
    examined: int = 0  # terminal frontier: the states whose fail-safe manoeuvres were replayed

    @property
    def summary(self) -> str:
        where = (f"between time steps {self.time_step - 1} and {self.time_step}" if self.between_time_steps
                 else f"at time step {self.time_step}")
        who = ", ".join(self.defeated_by) or "nothing named"
        seq = " ".join(self.actions)
        if self.terminal:
            return (f"every action sequence fails or ends its {self.layer}-period horizon in a state whose fail-safe "
                    f"manoeuvres are all defeated ({self.sequences} such terminal states, {self.examined} examined; "
                    f"e.g. after {seq}): the last manoeuvre meets {who} {where}")
        pairs = f"{self.sequences} (state, action) pair" + ("s" if self.sequences != 1 else "")
        return (f"every action sequence is defeated by time step {self.time_step}: the longest-lasting ones "
                f"({pairs} after {self.layer} periods, e.g. {seq}) meet {who} {where}")

    def to_dict(self) -> dict:
        return {"time_step": self.time_step, "defeated_by": list(self.defeated_by),
                "obstacle_ids": list(self.obstacle_ids), "offroad": self.offroad,
                "between_time_steps": self.between_time_steps, "actions": list(self.actions),
                "sequences": self.sequences, "layer": self.layer, "terminal": self.terminal, "examined": self.examined,
                "summary": self.summary}


def survival(graph: GameGraph, win_terminal: Optional[np.ndarray] = None, goal_wins: bool = False) -> list[np.ndarray]:
    """Per layer (N_t,) int64: the periods the controller can guarantee to stay safe from each state (``_WIN``:
    forever).  ``win_terminal`` (N_H,) bool: the horizon's winning states (default all: ``A[] safe``);
    ``goal_wins``: a transition that reaches the goal before anything unsafe wins (``A[ safe U goal ]``)."""
    h = len(graph.succ)
    last = len(graph.layers[h])
    win_t = np.ones(last, dtype=bool) if win_terminal is None else np.asarray(win_terminal, dtype=bool)
    out: list[np.ndarray] = [np.zeros(0, dtype=np.int64)] * (h + 1)
    out[h] = np.where(win_t, _WIN, 0).astype(np.int64)
    for t in range(h - 1, -1, -1):
        out[t] = _state_values(graph, t, out[t + 1], goal_wins).max(axis=1).clip(min=0)
    return out


def _state_values(graph: GameGraph, t: int, nxt: np.ndarray, goal_wins: bool,
                  rows: Optional[np.ndarray] = None) -> np.ndarray:
    """(N, A) survival of each (state, action) of layer ``t`` (of states ``rows``): its worst move's; an unsafe
    move ends it (0), a disallowed action is -1."""
    codes = graph.succ[t] if rows is None else graph.succ[t][rows]
    val = np.zeros(codes.shape, dtype=np.int64)
    safe = codes >= 0
    val[safe] = np.minimum(1 + nxt[codes[safe]], _WIN)
    if goal_wins:
        goal = graph.goal_safe[t] if rows is None else graph.goal_safe[t][rows]
        val[goal] = _WIN
    return np.where(codes[:, :, 0] >= UNSAFE, val.min(axis=2), -1)


def counterexample(graph: GameGraph, win_terminal: Optional[np.ndarray] = None, goal_wins: bool = False,
                   terminal_defeat: Optional[Callable[[np.ndarray, int], Optional[tuple[int, str]]]] = None,
                   max_terminals: int = 8) -> Optional[Counterexample]:
    """The counterexample of a complete graph whose root loses (None if the root wins or the graph is
    incomplete).  ``terminal_defeat(q, time_step)``: for a losing terminal state, the time step and text of the
    violation that defeats its last fail-safe manoeuvre (up to ``max_terminals`` frontier terminals are
    examined)."""
    game = graph.game
    if not graph.complete:
        return None
    if not graph.root_safe:
        q = graph.layers[0][:1]
        x, y, th, _ = game.dynamics.pose(game.ego_real(q))
        names, ids, off = _name_sample(game, x, y, th, game.time_step(0), q, None)
        return Counterexample(game.time_step(0), names, ids, off, False, (), 1, 0, False)
    surv = survival(graph, win_terminal, goal_wins)
    if surv[0][0] >= _WIN:
        return None
    h = len(graph.succ)
    # forward along the max-min play, remembering one parent (state, action) per state
    front = np.array([0], dtype=np.int64)
    parents: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = [(front, front, front)]
    t = 0
    while t < h and surv[t][front[0]] > 0:
        codes = graph.succ[t][front]  # (F, A, M)
        vals = _state_values(graph, t, surv[t + 1], goal_wins, front)  # (F, A)
        best = vals == surv[t][front][:, None]
        nv = np.where(codes >= 0, 1 + surv[t + 1][np.maximum(codes, 0)], -1)
        take = best[:, :, None] & (codes >= 0) & (nv == vals[:, :, None])  # the worst moves of the best actions
        fi, ai, mi = np.nonzero(take)
        children, first = np.unique(codes[fi, ai, mi], return_index=True)
        parents.append((children, front[fi[first]], ai[first]))
        front = children
        t += 1
    layer = t

    def path(s: int, t_: int) -> list[int]:
        acts = []
        while t_ > 0:
            children, ps, pa = parents[t_]
            i = int(np.searchsorted(children, s))
            acts.append(int(pa[i]))
            s, t_ = int(ps[i]), t_ - 1
        return acts[::-1]

    names_of = game.action_names
    if layer == h:  # terminal states that do not win
        best, hits = None, []
        examined = front[:max_terminals]
        for s in examined:
            got = terminal_defeat(graph.layers[h][s: s + 1], game.time_step(h)) if terminal_defeat else None
            if got is None:
                continue
            if best is None or got[0] > best[0]:
                best, hits = got, [(int(s), got[1])]
            elif got[0] == best[0]:
                hits.append((int(s), got[1]))
        if best is None:
            return Counterexample(game.time_step(h), (), (), False, False,
                                  tuple(names_of[a] for a in path(int(front[0]), h)), len(front), h, True,
                                  len(examined))
        text = " ".join(w for _, w in hits)
        names, ids = _names_in(text)
        return Counterexample(int(best[0]), names, ids, "drivable area" in text or "road" in text,
                              "between time steps" in text, tuple(names_of[a] for a in path(hits[0][0], h)),
                              len(front), h, True, len(examined))
    # the frontier's period replayed sub-step by sub-step, in chunks: the latest first violation
    step = np.full((len(front), game.n_actions), -1, dtype=np.int64)
    worst_m = np.zeros((len(front), game.n_actions), dtype=np.int64)
    for lo in range(0, len(front), FRONTIER_CHUNK):
        hi = min(lo + FRONTIER_CHUNK, len(front))
        tr = game.successors(graph.layers[layer][front[lo:hi]], layer, first_unsafe=True)
        first = np.where(tr.unsafe, tr.first_unsafe, game.k)  # (N, A, M)
        worst_m[lo:hi] = first.argmin(axis=2)  # the opponents' earliest violation per (state, action)
        got = np.take_along_axis(first, worst_m[lo:hi, :, None], axis=2)[:, :, 0]
        step[lo:hi] = np.where(tr.allowed, got, -1)
    latest = int(step.max()) if step.size else -1
    if latest < 0:  # no action is allowed from the frontier
        return Counterexample(game.time_step(layer), ("no allowed action",), (), False, False,
                              tuple(names_of[a] for a in path(int(front[0]), layer)), len(front), layer, False)
    pairs = np.argwhere(step == latest)
    ts = game.time_step(layer) + latest + 1
    continuous = getattr(game.options, "time", "sampled") == "continuous"
    names: list[str] = []
    ids: list[int] = []
    off_any = False
    named = pairs[:NAMED_PAIRS]
    rows = np.unique(named[:, 0])
    states = graph.layers[layer][front[rows]]
    tr = game.successors(states, layer, keep_sub=True, first_unsafe=True)
    for n_, a in named:
        n = int(np.searchsorted(rows, n_))
        m = int(worst_m[n_, a])
        sub = tr.sub[n, a, m]  # (k, D)
        x, y, th, _ = game.dynamics.pose(sub[latest: latest + 1])
        prev = None
        if continuous:
            before = game.ego_real(states[n: n + 1])[0] if latest == 0 else sub[latest - 1]
            e = game.dynamics.chord_bounds(game.ego_real(states[n: n + 1]), tr.sub[n: n + 1, :, m])[0, a, latest]
            prev = (before, float(e))
        if bool(tr.first_offroad[n, a, m]):
            off_any = True
            if "the road edge" not in names:
                names.append("the road edge")
            continue
        got, got_ids, _ = _name_sample(game, x, y, th, ts, states[n: n + 1], prev, move=m, substep=latest)
        for g, i in zip(got, got_ids):
            if g not in names:
                names.append(g)
                ids.append(i)
    n0, a0 = (int(v) for v in pairs[0])
    acts = tuple(names_of[a] for a in path(int(front[n0]), layer)) + (names_of[a0],)
    return Counterexample(int(ts), tuple(names), tuple(ids), off_any, continuous, acts, len(pairs), layer, False)


#: frontier states replayed per call of the successors
FRONTIER_CHUNK = 4096
#: the longest-lasting (state, action) pairs whose violation is named (the first ones of the frontier)
NAMED_PAIRS = 256


def _names_in(text: str) -> tuple[tuple[str, ...], tuple[int, ...]]:
    """The obstacles named in violation texts ("obstacle 5", "static obstacle 2"), and the road edge."""
    names, ids = [], []
    for static, oid in re.findall(r"(static )?obstacle (\d+)", text):
        name = f"{static}obstacle {oid}"
        if name not in names:
            names.append(name)
            ids.append(int(oid))
    if "drivable area" in text and "the road edge" not in names:
        names.append("the road edge")
    return tuple(names), tuple(ids)


def _name_sample(game, x, y, th, ts: int, q: np.ndarray, prev, move: int = 0, substep: int = 0):
    """(names, obstacle ids, offroad) of what the ego rectangle at (x, y, th) (each (1,)) at ``ts`` meets -- in
    continuous time (``prev`` = (the state one sub-step before, its chord bound)) what its swept area over
    [ts - 1, ts] meets --, one obstacle piece at a time with the game's kernels."""
    from ..game.predicates import rects_collide_by_swept_kernel

    pred = game.predicates
    x, y, th = (np.ascontiguousarray(np.ravel(v), dtype=float) for v in (x, y, th))
    corners = pred.corners(x, y, th)
    static = {o.id for o in game.task.static_obstacles}
    names: list[str] = []
    ids: list[int] = []

    def add(oid: int) -> None:
        name = f"static obstacle {oid}" if oid in static else f"obstacle {oid}"
        if name not in names:
            names.append(name)
            ids.append(int(oid))

    off = bool(pred.offroad(corners)[0])
    if prev is not None and pred.swept is not None and ts - 1 in pred.swept.rows:
        from ..geometry.swept import swept_collide, swept_hulls

        bx, by, bth, _ = game.dynamics.pose(np.asarray(prev[0], dtype=float)[None, :])
        c0 = pred.corners(*(np.ascontiguousarray(np.ravel(v), dtype=float) for v in (bx, by, bth)))
        hull, k = swept_hulls(np.ascontiguousarray(c0), np.ascontiguousarray(corners))
        e = np.array([prev[1]], dtype=float)
        table = pred.swept
        r = table.rows[int(ts) - 1]
        for j in range(int(table.offsets[r]), int(table.offsets[r + 1])):
            if swept_collide(hull, k, e, table.polys[j: j + 1], table.counts[j: j + 1], table.inflate[j: j + 1],
                             float(pred.margin))[0]:
                add(int(table.obstacle_ids[j]))
    elif pred.mode == "exact" and int(ts) in pred.table.rows:
        table = pred.table
        r = table.row(ts)
        for j in range(int(table.offsets[r]), int(table.offsets[r + 1])):
            if rects_collide_by_swept_kernel(corners, table.polys[j: j + 1], table.counts[j: j + 1],
                                             float(pred.margin))[0]:
                add(int(table.obstacle_ids[j]))
    elif pred.mode != "exact":  # circle covers: the obstacle whose occupancy is nearest (shapely)
        import shapely

        from ..scenario.shapes import Rectangle

        ego = Rectangle(game.task.ego.vehicle.length, game.task.ego.vehicle.width, (float(x[0]), float(y[0])),
                        float(th[0])).to_shapely()
        near = []
        for o in list(game.task.static_obstacles) + list(game.task.dynamic_obstacles):
            occ = o.shape if o.id in static else o.occupancy_at(ts)
            if occ is not None:
                near.append((float(shapely.distance(ego, occ.to_shapely())), o.id))
        if near:
            add(min(near)[1])
    opp = game.opponents
    if opp.count:
        d = game.dynamics.dim
        osub, _ = opp.advance(np.ascontiguousarray(q[:, d:]), game.task.dt, game.k)
        for o in range(opp.count):
            oc = opp.corners(np.array([osub[0, move, substep, o, 0]]), o)
            if bool(pred._pairwise(np.ascontiguousarray(corners), np.ascontiguousarray(oc.reshape(-1, 4, 2)))[0]):
                name = f"opponent {opp.paths[o].obstacle_id}"
                if name not in names:
                    names.append(name)
                    ids.append(int(opp.paths[o].obstacle_id))
    return tuple(names), tuple(ids), off
