"""Numba kernels evaluating flattened trees.

A flattened forest is five parallel arrays indexed by node: ``feature`` (the
observation or point-variable index tested, ``-1`` at a leaf), ``threshold``
(go to ``left`` when ``x[feature] <= threshold``, else ``right``) and the leaf
payload (``value``: a Q-value, or ``action``: an action id).
"""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _leaf(x, node, feature, threshold, left, right):
    while feature[node] >= 0:
        if x[feature[node]] <= threshold[node]:
            node = left[node]
        else:
            node = right[node]
    return node


@njit(cache=True)
def forest_qs(points, key_index, roots, feature, threshold, left, right, value):
    """Q-values ``(n, A)`` of every row of ``points`` (``(n, P)``), NaN where disallowed.

    ``roots[k, a]`` is the root node of action ``a``'s tree for discrete key ``k``
    (``-1``: not allowed); ``key_index[i] < 0`` means row ``i`` matches no key.
    """
    n = points.shape[0]
    n_actions = roots.shape[1]
    out = np.full((n, n_actions), np.nan)
    for i in range(n):
        k = key_index[i]
        if k < 0:
            continue
        for a in range(n_actions):
            r = roots[k, a]
            if r >= 0:
                out[i, a] = value[_leaf(points[i], r, feature, threshold, left, right)]
    return out


@njit(cache=True)
def forest_best(points, key_index, roots, minimize, feature, threshold, left, right, value):
    """The best allowed action per row (least Q if ``minimize[k]`` else greatest).

    Ties go to the lowest action id; ``-1`` where the key is unknown or no action is allowed.
    """
    n = points.shape[0]
    n_actions = roots.shape[1]
    out = np.full(n, -1, np.int64)
    for i in range(n):
        k = key_index[i]
        if k < 0:
            continue
        best = -1
        best_q = 0.0
        lowest = minimize[k]
        for a in range(n_actions):
            r = roots[k, a]
            if r < 0:
                continue
            q = value[_leaf(points[i], r, feature, threshold, left, right)]
            if best < 0 or (lowest and q < best_q) or ((not lowest) and q > best_q):
                best = a
                best_q = q
        out[i] = best
    return out


@njit(cache=True)
def tree_actions(x, valid, feature, threshold, left, right, action):
    """The leaf action of a decision tree per row of ``x``; ``-1`` where ``valid`` is False."""
    n = x.shape[0]
    out = np.full(n, -1, np.int64)
    for i in range(n):
        if valid[i]:
            out[i] = action[_leaf(x[i], 0, feature, threshold, left, right)]
    return out


@njit(cache=True)
def tree_leaves(x, feature, threshold, left, right):
    """The leaf node index reached by every row of ``x``."""
    n = x.shape[0]
    out = np.empty(n, np.int64)
    for i in range(n):
        out[i] = _leaf(x[i], 0, feature, threshold, left, right)
    return out
