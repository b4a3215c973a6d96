"""The query expression compiler (vectorised numpy) against a plain-Python scalar interpreter."""
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from commonupproad.game import GameModel
from commonupproad.query import UnsupportedQuery, parse_expression
from commonupproad.query.errors import EvaluationError
from commonupproad.uppaal.lang import ast as A
from commonupproad.query.expressions import builtin_property, compile_expression, unparse
from commonupproad.scenario import load_task
from commonupproad.scenario.demos import DEMOS


@pytest.fixture(scope="module")
def game(demo_dir):
    return GameModel(load_task(demo_dir["overtake"]), DEMOS["overtake"].options())


@pytest.fixture(scope="module")
def layers(game):
    """Two layers of real successors of the initial state (no full exploration)."""
    q0 = game.initial_state()[None, :]
    tr = game.successors(q0, 0)
    l1 = np.unique(tr.nxt.reshape(-1, game.dim), axis=0)
    tr2 = game.successors(l1[:4], 1)
    l2 = np.unique(tr2.nxt.reshape(-1, game.dim), axis=0)
    return [q0, l1, l2]


# ---------------------------------------------------------------- reference interpreter
def reference(e, game, q, t):
    """Evaluate ``e`` on ONE state with Python scalars (the semantics documented in query.expressions)."""
    k = e.kind
    if k in ("int", "double", "bool"):
        return e.value
    if k == "id":
        n = e.value
        real = game.ego_real(q[None, :])
        x, y, th, v = (float(np.asarray(a).reshape(-1)[0]) for a in game.dynamics.pose(real))
        alias = {"x": x, "y": y, "theta": th, "orientation": th, "heading": th, "psi": th, "v": v,
                 "velocity": v, "speed": v}
        if n in alias:
            return alias[n]
        if n in ("time", "t"):
            return t * game.period
        if n in ("step", "counter"):
            return t
        if n == "time_step":
            return game.t0 + t * game.k
        if n == "MAXT":
            return game.horizon
        return int(q[list(game.state_labels).index(n)])
    if k == "call":
        f = e.value
        if f in ("collide", "offroad", "goal"):
            off, col, goal = game.check_states(q[None, :], t)
            return bool({"offroad": off, "collide": col, "goal": goal}[f][0])
        args = [_n(reference(a, game, q, t)) for a in e.args]
        if f in ("min", "max") and any(isinstance(a, float) and math.isnan(a) for a in args):
            return math.nan  # NaN (a float division or % by zero) propagates, as numpy's minimum/maximum
        out = {"abs": abs, "min": min, "max": max}[f](*args)
        return float(out) if any(isinstance(a, float) for a in args) else out  # int with float: float
    if k == "index":
        return int(q[reference(e.args[1], game, q, t)])
    if k == "unary":
        v = reference(e.args[0], game, q, t)
        return (not _b(v)) if e.op == "!" else (-_n(v) if e.op == "-" else _n(v))
    if k == "ternary":  # as in C, only the chosen branch is evaluated
        cond, then, other = e.args
        c = reference(cond, game, q, t)
        out = reference(then if _b(c) else other, game, q, t)
        # as in C, ``c ? int : double`` is a double (numpy's where promotes the same way)
        return float(out) if _is_float(then, game, q, t) or _is_float(other, game, q, t) else out
    assert k == "binary", k
    op = e.op
    left, right = e.args
    if op in ("&&", "||", "imply"):  # as in C, the right operand only where the left one does not decide
        lv = _b(reference(left, game, q, t))
        if op == "&&":
            return lv and _b(reference(right, game, q, t))
        if op == "||":
            return lv or _b(reference(right, game, q, t))
        return (not lv) or _b(reference(right, game, q, t))
    lv, rv = reference(left, game, q, t), reference(right, game, q, t)
    a, b = _n(lv), _n(rv)
    if op in ("<", "<=", ">", ">=", "==", "!="):
        return {"<": a < b, "<=": a <= b, ">": a > b, ">=": a >= b, "==": a == b, "!=": a != b}[op]
    if op == "+":
        return a + b
    if op == "-":
        return a - b
    if op == "*":
        return a * b
    ints = isinstance(a, int) and isinstance(b, int)
    if b == 0:  # a zero divisor in a state whose value counts is an error, for ints and doubles alike
        raise ZeroDivisionError(op)
    if op == "/":
        if ints:
            return int(a / b) if abs(a) < 2 ** 52 else (abs(a) // abs(b)) * (1 if (a < 0) == (b < 0) else -1)
        return float(np.float64(a) / np.float64(b))
    if op == "%":
        if ints:
            return int(math.fmod(a, b))
        return math.fmod(a, b)
    raise AssertionError(op)


def _is_float(e, game, q, t) -> bool:
    """Whether ``e`` has type double (its value's type where it has one; a branch not taken may divide by 0)."""
    try:
        return isinstance(reference(e, game, q, t), float)
    except ZeroDivisionError:
        return _static_float(e)


def _static_float(e) -> bool:
    if e.kind in ("int", "double"):
        return e.kind == "double"
    if e.kind == "binary" and e.op in ("+", "-", "*", "/", "%"):
        return _static_float(e.args[0]) or _static_float(e.args[1])
    if e.kind == "unary" and e.op == "-":
        return _static_float(e.args[0])
    if e.kind == "ternary":
        return _static_float(e.args[1]) or _static_float(e.args[2])
    if e.kind == "call" and e.value in ("abs", "min", "max"):
        return any(_static_float(a) for a in e.args)
    return False


def _b(v):
    return bool(v)


def _n(v):
    return int(v) if isinstance(v, bool) else v


NAMES = ["x", "y", "v", "theta", "time", "step", "time_step", "MAXT", "x", "velocity", "orientation"]


def exprs(game):
    labels = [l for l in game.state_labels if l not in ("x", "y", "v", "theta", "psi")]
    leaf = st.one_of(
        st.integers(0, 5).map(A.num),  # the parser makes negative numbers with unary minus
        st.sampled_from([0.5, 2.25, 1.5, 10.0]).map(A.num),
        st.booleans().map(A.boolean),
        st.sampled_from(NAMES + labels).map(A.name),
        st.sampled_from(["collide", "offroad", "goal"]).map(A.call),
        st.integers(0, game.dim - 1).map(lambda i: A.index(A.name("state"), A.num(i))),
    )

    def extend(children):
        return st.one_of(
            st.tuples(st.sampled_from(["!", "-"]), children).map(lambda p: A.unary(*p)),
            st.tuples(st.sampled_from(["&&", "||", "imply", "<", "<=", ">", ">=", "==", "!=", "+", "-", "*",
                                       "/", "%"]), children, children).map(lambda p: A.binary(*p)),
            st.tuples(st.sampled_from(["abs", "min", "max"]), children, children).map(
                lambda p: A.call(p[0], p[1]) if p[0] == "abs" else A.call(p[0], p[1], p[2])),
            st.tuples(children, children, children).map(lambda p: A.conditional(*p)),
        )

    return st.recursive(leaf, extend, max_leaves=6)


def _value_or_none(e, game, q, t):
    try:
        return reference(e, game, q, t)
    except ZeroDivisionError:  # a deeper zero divisor: the walk below finds it
        return None


def _has_zero_divisor(e, game, layers) -> bool:
    """Some ``/`` or ``%`` in ``e`` whose divisor is 0 in every state of every layer."""
    stack = [e]
    while stack:
        n = stack.pop()
        if n.kind == "binary" and n.op in ("/", "%") and all(_value_or_none(n.args[1], game, q, t) == 0
                                                             for t, layer in enumerate(layers) for q in layer):
            return True
        stack += list(n.args)
    return False


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_compiled_matches_the_scalar_reference(game, layers, data):
    e = data.draw(exprs(game))
    try:
        c = compile_expression(e, game)
    except UnsupportedQuery as exc:  # a constant zero divisor is refused, not evaluated to inf or 0
        assert "by zero" in str(exc)
        assert _has_zero_divisor(e, game, layers), unparse(e)
        return
    for t, layer in enumerate(layers):
        want = []
        for q in layer:
            try:
                want.append(reference(e, game, q, t))
            except ZeroDivisionError:
                want.append(ZeroDivisionError)
        if ZeroDivisionError in want:  # a zero divisor where its value counts: one clear error
            with pytest.raises(EvaluationError, match="by zero"):
                c(layer, t)
            continue
        with np.errstate(all="ignore"):
            got = c(layer, t)
        assert got.shape == (len(layer),)
        for g, w in zip(got, want):
            if isinstance(w, float) and math.isnan(w):
                assert np.isnan(g), (unparse(e), g, w)
            else:
                assert float(g) == pytest.approx(float(w), rel=1e-12, abs=1e-12), (unparse(e), t, g, w)
    # the text form re-parses to the same tree
    assert parse_expression(unparse(e)) == e


def test_names_mean_what_the_docs_say(game, layers):
    layer = layers[1]
    x, y, th, v = game.dynamics.pose(game.ego_real(layer))

    def ev(text, t=1):
        return compile_expression(parse_expression(text), game)(layer, t)

    assert np.allclose(ev("x"), x) and np.allclose(ev("y"), y) and np.allclose(ev("velocity"), v)
    assert np.allclose(ev("orientation"), th) and np.allclose(ev("speed * 3.6"), v * 3.6)
    assert np.all(ev("time", 1) == game.period) and np.all(ev("step", 1) == 1)
    assert np.all(ev("time_step", 1) == game.time_step(1)) and np.all(ev("MAXT") == game.horizon)
    off, col, goal = game.check_states(layer, 1)
    assert np.array_equal(ev("!collide() && !offroad()"), ~off & ~col)
    assert np.array_equal(ev("!dStateEgo.detection.collide"), ~col)
    assert np.array_equal(ev("goal() || x > 1e9"), goal)
    assert np.allclose(ev("dist_goal()"), game.distance_to_goal(layer))
    raw = [i for i, l in enumerate(game.state_labels) if l not in ("x", "y", "v", "theta", "psi")]
    assert raw, "the game has no non-alias state label"
    i = raw[0]
    assert np.array_equal(ev(f"{game.state_labels[i]}"), layer[:, i])  # a label is its raw integer
    assert np.array_equal(ev(f"state[{i}]"), layer[:, i])
    assert np.allclose(ev("x"), game.ego_real(layer)[:, 0])  # an alias wins over the label "x" (SI)


def test_builtin_properties_are_recognised():
    assert builtin_property(parse_expression("!collide() && !offroad()")) == "safe"
    assert builtin_property(parse_expression("!offroad() && !collide()")) == "safe"
    assert builtin_property(parse_expression("!(collide() || offroad())")) == "safe"
    assert builtin_property(parse_expression("!dStateEgo.detection.collide && !dStateEgo.detection.outside")) \
        == "safe"
    assert builtin_property(parse_expression("goal()")) == "goal"
    assert builtin_property(parse_expression("goal() && v > 1")) is None
    assert builtin_property(parse_expression("!collide()")) is None


@pytest.mark.parametrize("text,word", [
    ("banana > 1", "unknown name 'banana'"),
    ("D > 3", "accumulated cost"),
    ("reward", "accumulated cost"),
    ("foo(1)", "unknown function"),
    ("collide(1)", "no arguments"),
    ("state[99]", "out of range"),
    ("state[step]", "constant"),
    ("a.b[1]", "only state[i]"),
    ("min(1)", "takes 2 arguments"),
])
def test_bad_expressions_are_one_line_errors(game, text, word):
    with pytest.raises(UnsupportedQuery, match=word.replace("[", r"\[")) as info:
        compile_expression(parse_expression(text), game)
    assert "\n" not in str(info.value)


def test_constants(game):
    assert compile_expression(parse_expression("MAXT * 2 + 1"), game).value() == 2 * game.horizon + 1
    with pytest.raises(UnsupportedQuery, match="constant"):
        compile_expression(parse_expression("x + 1"), game).value()
