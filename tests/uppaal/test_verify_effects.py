"""Hidden state leaves: every operation that inspects a value raises and is recorded; moving one around
(assigning, copying an aggregate that holds it) does not.  The learned effects of a move rest on this."""
from __future__ import annotations

import math
import operator

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from commonupproad.uppaal.evaluate.runtime import copy_value
from commonupproad.uppaal.verify.effects import INSPECTED, Hidden, HiddenRead, MoveEffects, successor_function

BINARY = [operator.add, operator.sub, operator.mul, operator.truediv, operator.floordiv, operator.mod,
          operator.pow, operator.and_, operator.or_, operator.xor, operator.lshift, operator.rshift,
          operator.eq, operator.ne, operator.lt, operator.le, operator.gt, operator.ge, min, max, divmod,
          math.fmod, math.atan2, math.hypot]
UNARY = [bool, int, float, hash, abs, round, math.floor, math.ceil, math.trunc, math.cos, math.sqrt, operator.neg,
         operator.pos, operator.invert, operator.not_, operator.index, len, list, iter, str.format.__get__("{:d}"),
         lambda h: h[0], lambda h: 1 in h, lambda h: h(), lambda h: np.array([h], np.int64),
         lambda h: np.array((h, 1), np.float64), lambda h: {h: 1}, lambda h: [1, 2][h], lambda h: 3 if h else 4,
         lambda h: h and 1, lambda h: sum([1, h])]


@given(st.sampled_from(BINARY), st.one_of(st.integers(-5, 5), st.floats(-3, 3), st.booleans()), st.booleans())
def test_binary_operations_on_a_hidden_leaf_raise_and_are_recorded(op, other, left):
    h = Hidden(7)
    del INSPECTED[:]
    with pytest.raises(Exception):
        op(h, other) if left else op(other, h)
    assert INSPECTED and set(INSPECTED) == {7}


@given(st.sampled_from(UNARY), st.integers(0, 99))
def test_unary_inspections_of_a_hidden_leaf_raise_and_are_recorded(op, leaf):
    h = Hidden(leaf)
    del INSPECTED[:]
    with pytest.raises(Exception):
        op(h)
    assert INSPECTED and set(INSPECTED) == {leaf}


def test_moving_a_hidden_leaf_inspects_nothing():
    h, g = Hidden(1), Hidden(2)
    del INSPECTED[:]
    v = [[h, 3], [g, 4.5], True]
    c = copy_value(v)  # marshal refuses the placeholders: the recursive copy keeps them
    assert c[0][0] is h and c[1][0] is g and c[0] is not v[0]
    c[0][:] = c[1][:]
    assert c[0][0] is g
    assert [h, 1] == [h, 1]  # a list compares its elements by identity first: the same leaf equals itself
    assert not INSPECTED
    with pytest.raises(HiddenRead):
        _ = [h] == [g]


def test_effects_are_learned_from_the_leaves_a_move_inspects():
    """A move ``b = a; if (c > 0) d = 1`` over leaves 1-4: it needs c only (a is moved, b and d written)."""
    ns = {}

    def load(s):
        ns.update(a=s[1], b=s[2], c=s[3], d=s[4])

    def read():
        return ns["a"], ns["b"], ns["c"], ns["d"]

    def run():
        ns["b"] = ns["a"]
        if ns["c"] > 0:
            ns["d"] = 1
        return True

    class Learning(MoveEffects):
        WARMUP = 0

    m = Learning((1, 2, 3, 4), (1,), lambda: (load, read), run, load)
    for s in [(0, 5, 6, 1, 0), (0, 8, 9, 1, 7), (0, 2, 2, 0, 3), (0, 1, 1, 0, 0), (0, 5, 6, 1, 0)]:
        e = m.effect(s)
        load(s)
        run()
        assert e(s) == (1,) + read()
    assert m.visible == (3,)
    assert len(m.table) == 2 and m.reused == 3


@given(st.lists(st.integers(-9, 9), min_size=1, max_size=12), st.data())
def test_successor_functions_set_and_move_leaves(state, data):
    """The generated successor of a learned effect against setting and moving leaves one by one."""
    n = data.draw(st.integers(0, min(3, len(state))))
    locs = tuple(data.draw(st.lists(st.integers(0, 4), min_size=n, max_size=n)))
    positions = list(range(n, len(state)))
    changed = data.draw(st.lists(st.sampled_from(positions), unique=True)) if positions else []
    consts, moves = [], []
    for p in changed:
        if data.draw(st.booleans()):
            consts.append((p, data.draw(st.one_of(st.integers(), st.booleans(), st.floats(allow_nan=False)))))
        else:
            moves.append((p, data.draw(st.sampled_from(positions))))
    want = list(state)
    want[:n] = locs
    for p, v in consts:
        want[p] = v
    for p, q in moves:
        want[p] = state[q]
    got = successor_function(locs, consts, moves)(tuple(state))
    assert got == tuple(want) and [type(x) for x in got] == [type(x) for x in want]
