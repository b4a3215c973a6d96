"""Numba kernels that build and simplify decision trees (see :mod:`.decision_tree`).

Node arrays as in :mod:`._kernels`, plus ``full`` (True when every cell under
the node has an action).  ``action == UNASSIGNED`` marks a leaf not yet given
an action.  Cells and boxes are half-open per dimension: ``lo < x <= hi``.
"""
from __future__ import annotations

import numpy as np
from numba import njit, types
from numba.typed import Dict

UNASSIGNED = -2

_KEY = types.Tuple((types.int64, types.float64, types.int64, types.int64))


@njit(cache=True)
def _grown(a, size):
    out = np.empty(size, a.dtype)
    out[: a.size] = a
    return out


@njit(cache=True)
def insert_boxes(feature, threshold, left, right, action, full, n, root, clo, chi, los, his, acts):
    """Insert boxes ``los[i] < x <= his[i]`` with action ``acts[i]``, in order, under ``root``.

    Each box gets the part of its region still unassigned (splitting leaves only
    where the box ends inside an unassigned cell); assigned cells and full
    subtrees are skipped.  ``clo``/``chi`` is ``root``'s cell (restored on
    return).  Returns the (possibly reallocated) arrays and the new node count.
    """
    d = clo.size
    cap_stack = 64
    s_node = np.empty(cap_stack, np.int64)
    s_phase = np.empty(cap_stack, np.int64)
    s_old = np.empty(cap_stack, np.float64)
    for i in range(los.shape[0]):
        if full[root]:
            break
        lo = los[i]
        hi = his[i]
        a = acts[i]
        sp = 1
        s_node[0] = root
        s_phase[0] = 0
        while sp > 0:
            node = s_node[sp - 1]
            phase = s_phase[sp - 1]
            f = feature[node]
            if phase == 0:
                if full[node]:
                    sp -= 1
                    continue
                if f < 0:
                    # carve the box out of this unassigned leaf
                    if n + 4 * d + 2 > feature.size:
                        size = 2 * feature.size + 4 * d + 2
                        feature = _grown(feature, size)
                        threshold = _grown(threshold, size)
                        left = _grown(left, size)
                        right = _grown(right, size)
                        action = _grown(action, size)
                        full = _grown(full, size)
                    cur = node
                    for j in range(d):
                        for side in range(2):
                            if side == 0:
                                cut = clo[j] < lo[j]
                                b = lo[j]
                            else:
                                cut = hi[j] < chi[j]
                                b = hi[j]
                            if not cut:
                                continue
                            old_action = action[cur]
                            for c in range(2):
                                feature[n + c] = -1
                                threshold[n + c] = 0.0
                                left[n + c] = -1
                                right[n + c] = -1
                                action[n + c] = old_action
                                full[n + c] = False
                            feature[cur] = j
                            threshold[cur] = b
                            left[cur] = n
                            right[cur] = n + 1
                            action[cur] = -1
                            full[cur] = False
                            cur = n + 1 if side == 0 else n
                            n += 2
                    action[cur] = a
                    full[cur] = True
                    full[node] = cur == node
                    sp -= 1
                    continue
                s_phase[sp - 1] = 1
                b = threshold[node]
                if lo[f] < b:
                    if sp == cap_stack:
                        cap_stack *= 2
                        s_node = _grown(s_node, cap_stack)
                        s_phase = _grown(s_phase, cap_stack)
                        s_old = _grown(s_old, cap_stack)
                    s_old[sp - 1] = chi[f]
                    chi[f] = b
                    s_node[sp] = left[node]
                    s_phase[sp] = 0
                    sp += 1
                continue
            b = threshold[node]
            if phase == 1:
                if lo[f] < b:
                    chi[f] = s_old[sp - 1]
                s_phase[sp - 1] = 2
                if hi[f] > b:
                    if sp == cap_stack:
                        cap_stack *= 2
                        s_node = _grown(s_node, cap_stack)
                        s_phase = _grown(s_phase, cap_stack)
                        s_old = _grown(s_old, cap_stack)
                    s_old[sp - 1] = clo[f]
                    clo[f] = b
                    s_node[sp] = right[node]
                    s_phase[sp] = 0
                    sp += 1
                continue
            # phase 2
            if hi[f] > b:
                clo[f] = s_old[sp - 1]
            full[node] = full[left[node]] and full[right[node]]
            sp -= 1
    return feature, threshold, left, right, action, full, n


@njit(cache=True)
def canonical(feature, threshold, left, right, action, d):
    """Simplify bottom-up: skip splits the cell decides, collapse splits over identical subtrees.

    Returns ``(e_feature, e_threshold, e_low, e_high, e_action, e_size, count, root)``:
    the distinct canonical subtrees (children before parents) and the root's id.
    """
    n = feature.size
    e_feature = np.empty(n, np.int64)
    e_threshold = np.empty(n, np.float64)
    e_low = np.empty(n, np.int64)
    e_high = np.empty(n, np.int64)
    e_action = np.empty(n, np.int64)
    e_size = np.empty(n, np.int64)
    count = 0
    table = Dict.empty(key_type=_KEY, value_type=types.int64)
    clo = np.full(d, -np.inf)
    chi = np.full(d, np.inf)
    cap = 64
    s_node = np.empty(cap, np.int64)
    s_phase = np.empty(cap, np.int64)
    s_old = np.empty(cap, np.float64)
    s_low = np.empty(cap, np.int64)
    sp = 1
    s_node[0] = 0
    s_phase[0] = 0
    ret = -1
    while sp > 0:
        node = s_node[sp - 1]
        phase = s_phase[sp - 1]
        if phase == 0:
            # follow splits the cell already decides
            while feature[node] >= 0:
                f = feature[node]
                if chi[f] <= threshold[node]:
                    node = left[node]
                elif clo[f] >= threshold[node]:
                    node = right[node]
                else:
                    break
            s_node[sp - 1] = node
            f = feature[node]
            if f < 0:
                key = (np.int64(-1), 0.0, action[node], np.int64(0))
                if key in table:
                    ret = table[key]
                else:
                    ret = count
                    table[key] = count
                    e_feature[count] = -1
                    e_threshold[count] = 0.0
                    e_low[count] = -1
                    e_high[count] = -1
                    e_action[count] = action[node]
                    e_size[count] = 1
                    count += 1
                sp -= 1
                continue
            if sp == cap:
                cap *= 2
                s_node = _grown(s_node, cap)
                s_phase = _grown(s_phase, cap)
                s_old = _grown(s_old, cap)
                s_low = _grown(s_low, cap)
            s_phase[sp - 1] = 1
            s_old[sp - 1] = chi[f]
            chi[f] = threshold[node]
            s_node[sp] = left[node]
            s_phase[sp] = 0
            sp += 1
            continue
        f = feature[node]
        b = threshold[node]
        if phase == 1:
            chi[f] = s_old[sp - 1]
            s_low[sp - 1] = ret
            s_phase[sp - 1] = 2
            s_old[sp - 1] = clo[f]
            clo[f] = b
            s_node[sp] = right[node]
            s_phase[sp] = 0
            sp += 1
            continue
        clo[f] = s_old[sp - 1]
        low_id = s_low[sp - 1]
        high_id = ret
        if low_id == high_id:
            ret = low_id
        else:
            key = (f, b, low_id, high_id)
            if key in table:
                ret = table[key]
            else:
                ret = count
                table[key] = count
                e_feature[count] = f
                e_threshold[count] = b
                e_low[count] = low_id
                e_high[count] = high_id
                e_action[count] = -1
                e_size[count] = 1 + e_size[low_id] + e_size[high_id]
                count += 1
        sp -= 1
    return e_feature, e_threshold, e_low, e_high, e_action, e_size, count, ret


@njit(cache=True)
def expand(e_feature, e_threshold, e_low, e_high, e_action, e_size, root):
    """Pre-order node arrays of canonical subtree ``root`` (shared subtrees copied)."""
    n = e_size[root]
    feature = np.empty(n, np.int64)
    threshold = np.empty(n, np.float64)
    left = np.full(n, -1, np.int64)
    right = np.full(n, -1, np.int64)
    action = np.empty(n, np.int64)
    stack_c = np.empty(n, np.int64)
    stack_parent = np.empty(n, np.int64)
    stack_side = np.empty(n, np.int64)
    sp = 1
    stack_c[0] = root
    stack_parent[0] = -1
    stack_side[0] = 0
    i = 0
    while sp > 0:
        sp -= 1
        c = stack_c[sp]
        parent = stack_parent[sp]
        if parent >= 0:
            if stack_side[sp] == 0:
                left[parent] = i
            else:
                right[parent] = i
        feature[i] = e_feature[c]
        threshold[i] = e_threshold[c]
        action[i] = e_action[c]
        if e_feature[c] >= 0:
            stack_c[sp] = e_high[c]
            stack_parent[sp] = i
            stack_side[sp] = 1
            stack_c[sp + 1] = e_low[c]
            stack_parent[sp + 1] = i
            stack_side[sp + 1] = 0
            sp += 2
        i += 1
    return feature, threshold, left, right, action


@njit(cache=True)
def depths(feature, left, right):
    """Depth (in splits) of every node; root 0 at depth 0."""
    n = feature.size
    out = np.zeros(n, np.int64)
    stack = np.empty(n + 1, np.int64)
    sp = 1
    stack[0] = 0
    while sp > 0:
        sp -= 1
        node = stack[sp]
        if feature[node] >= 0:
            out[left[node]] = out[node] + 1
            out[right[node]] = out[node] + 1
            stack[sp] = left[node]
            stack[sp + 1] = right[node]
            sp += 2
    return out


@njit(cache=True)
def leaf_boxes(feature, threshold, left, right, d):
    """``(nodes, lo, hi)`` of every leaf in pre-order: its cell is ``lo < x <= hi``
    (empty, ``lo >= hi`` somewhere, for a leaf under contradictory splits)."""
    n = feature.size
    n_leaves = 0
    for i in range(n):
        if feature[i] < 0:
            n_leaves += 1
    nodes = np.empty(n_leaves, np.int64)
    lo = np.empty((n_leaves, d))
    hi = np.empty((n_leaves, d))
    clo = np.full(d, -np.inf)
    chi = np.full(d, np.inf)
    # frames: node, phase, saved bound
    s_node = np.empty(n + 1, np.int64)
    s_phase = np.empty(n + 1, np.int64)
    s_old = np.empty(n + 1, np.float64)
    sp = 1
    s_node[0] = 0
    s_phase[0] = 0
    k = 0
    while sp > 0:
        node = s_node[sp - 1]
        phase = s_phase[sp - 1]
        f = feature[node]
        if f < 0:
            nodes[k] = node
            lo[k] = clo
            hi[k] = chi
            k += 1
            sp -= 1
            continue
        if phase == 0:
            s_phase[sp - 1] = 1
            s_old[sp - 1] = chi[f]
            chi[f] = min(chi[f], threshold[node])
            s_node[sp] = left[node]
            s_phase[sp] = 0
            sp += 1
        elif phase == 1:
            chi[f] = s_old[sp - 1]
            s_phase[sp - 1] = 2
            s_old[sp - 1] = clo[f]
            clo[f] = max(clo[f], threshold[node])
            s_node[sp] = right[node]
            s_phase[sp] = 0
            sp += 1
        else:
            clo[f] = s_old[sp - 1]
            sp -= 1
    return nodes, lo, hi


@njit(cache=True)
def reached(feature, left, right):
    """Which nodes are reachable from root 0 (assumes each node has at most one parent)."""
    n = feature.size
    seen = np.zeros(n, np.bool_)
    stack = np.empty(n + 1, np.int64)
    sp = 1
    stack[0] = 0
    while sp > 0:
        sp -= 1
        node = stack[sp]
        seen[node] = True
        if feature[node] >= 0:
            stack[sp] = left[node]
            stack[sp + 1] = right[node]
            sp += 2
    return seen
