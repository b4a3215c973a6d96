"""Copies of aggregate values (nested lists) made by the generated code: equal values and types, no
list shared with the original, whatever the nesting, and the same as the plain recursive copy."""
from __future__ import annotations

import math

from hypothesis import given
from hypothesis import strategies as st

from commonupproad.uppaal.evaluate.runtime import copy_value

SCALARS = st.one_of(st.integers(-2 ** 31, 2 ** 31 - 1), st.booleans(),
                    st.floats(allow_nan=True, allow_infinity=True))
VALUES = st.recursive(st.lists(SCALARS, max_size=5), lambda inner: st.lists(st.one_of(inner, SCALARS), max_size=5),
                      max_leaves=40)


def _recursive(v):
    return [_recursive(x) if type(x) is list else x for x in v] if type(v) is list else v


def _same(a, b) -> bool:
    if type(a) is not type(b):
        return False
    if type(a) is list:
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if type(a) is float:
        return (math.isnan(a) and math.isnan(b)) or (a == b and math.copysign(1, a) == math.copysign(1, b))
    return a == b


def _lists(v, out):
    if type(v) is list:
        out.append(id(v))
        for x in v:
            _lists(x, out)
    return out


@given(VALUES)
def test_copy_is_a_deep_copy(v):
    c = copy_value(v)
    assert _same(c, v) and _same(c, _recursive(v))
    assert not set(_lists(c, [])) & set(_lists(v, []))


def test_shared_sub_lists_become_separate_copies():
    inner = [1, 2]
    v = [inner, inner, 3.5]
    c = copy_value(v)
    assert c == v and c[0] is not c[1] and c[0] is not inner
    c[0][0] = 9
    assert c[1][0] == 1


def test_scalars_and_unmarshallable_leaves_are_kept():
    from fractions import Fraction

    assert copy_value(5) == 5
    f = Fraction(1, 3)
    v = [[f, 1], True]
    c = copy_value(v)
    assert c == v and c[0] is not v[0] and c[0][0] is f
