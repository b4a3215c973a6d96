"""Verification under a strategy: ``A[] safe under S`` and ``A<> goal under S``.

The controller plays *every* action the strategy permits (all of them on
ties) and the opponents every move; the property must hold on all runs.
A state in which the strategy permits nothing is a deadlock: it fails
``A<>`` and, before the horizon, ``A[]`` too (the run cannot continue).
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Optional

import numpy as np
from numba import njit

from .explore import GameGraph
from .fixpoint import INCONCLUSIVE, NOT_SATISFIED, SATISFIED


@njit(cache=True)
def layer_verify(succ, goal, win_next, mask, reach):
    """One backward step of the universal check: win (N,) and, per state, a failing action (-1 if none)."""
    n, na, nm = succ.shape
    win = np.zeros(n, dtype=np.bool_)
    witness = np.full(n, -1, dtype=np.int64)
    for i in range(n):
        any_action = False
        ok = True
        for a in range(na):
            if succ[i, a, 0] == -2 or not mask[i, a]:
                continue
            any_action = True
            for j in range(nm):
                c = succ[i, a, j]
                good = (c >= 0 and win_next[c]) or (reach and goal[i, a, j])
                if not good:
                    ok = False
                    witness[i] = a * nm + j
                    break
            if not ok:
                break
        win[i] = ok and any_action
    return win, witness


@dataclass(eq=False)
class VerificationResult:
    objective: str
    verdict: str
    win: list[np.ndarray]
    counterexample: Optional[list[tuple[int, int, int]]]  # (layer index of state, action, move) per step
    seconds: float


def verify_under(graph: GameGraph, allowed: list[np.ndarray], objective: str = "A[] safe") -> VerificationResult:
    """Check ``objective`` ("A[] safe" or "A<> goal") on every run that follows the permitted actions."""
    if objective not in ("A[] safe", "A<> goal"):
        raise ValueError(f"unknown objective {objective!r}")
    start = time.perf_counter()
    if not graph.complete:
        return VerificationResult(objective, INCONCLUSIVE, [], None, time.perf_counter() - start)
    reach = objective == "A<> goal"
    h = len(graph.succ)
    win: list[np.ndarray] = [np.zeros(0, dtype=bool)] * (h + 1)
    win[h] = np.full(len(graph.layers[h]), not reach, dtype=bool)
    witness: list[np.ndarray] = [np.zeros(0, dtype=np.int64)] * h
    for t in range(h - 1, -1, -1):
        win[t], witness[t] = layer_verify(graph.succ[t], graph.goal[t], win[t + 1], allowed[t], reach)
    if reach and graph.root_goal:
        ok = True
    elif not graph.root_safe:
        ok = False
    else:
        ok = bool(win[0][0]) if h else (not reach)
    trace = None if ok else _counterexample(graph, witness, win)
    seconds = time.perf_counter() - start
    graph.stats.add_time(f"verify {objective}", seconds)
    return VerificationResult(objective, SATISFIED if ok else NOT_SATISFIED, win, trace, seconds)


def _counterexample(graph: GameGraph, witness: list[np.ndarray], win: list[np.ndarray]):
    """Follow failing (action, move) choices from the initial state until the property breaks."""
    trace = []
    i = 0
    nm = graph.succ[0].shape[2] if graph.succ else 1
    for t in range(len(graph.succ)):
        w = int(witness[t][i]) if len(witness[t]) else -1
        if w < 0:  # deadlock: no permitted action
            trace.append((i, -1, -1))
            break
        a, m = divmod(w, nm)
        trace.append((i, a, m))
        c = int(graph.succ[t][i, a, m])
        if c < 0:
            break
        i = c
    return trace
