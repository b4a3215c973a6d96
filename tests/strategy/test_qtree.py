"""QTree evaluation against independent oracles: the plain reference evaluator
(strategy_cases.ref_predict) and the authors' own reader, the ``stratetrees`` package."""
from __future__ import annotations

import math

import numpy as np
import pytest
from strategy_cases import (
    SHARED_NAMES,
    authored_grid,
    authored_strategy,
    leaf_centres,
    ref_predict,
    ref_qs,
    ref_value,
    sample_observations,
    shared_strategy,
    split_bounds,
)

from commonupproad.strategy import QTree, load_strategy

N_SAMPLES = 10_000


@pytest.fixture(scope="module", params=SHARED_NAMES)
def shared_case(request, shared_dir):
    path = shared_strategy(shared_dir, request.param)
    return path, load_strategy(path), QTree.load(path)


def test_predict_matches_reference(shared_case):
    _, doc, qt = shared_case
    x = np.vstack([sample_observations(qt, doc, N_SAMPLES, seed=1), leaf_centres(qt)])
    got, state = qt.predict(x)
    assert state is None
    assert got.shape == (len(x),) and got.dtype == np.int64
    expected = np.array([ref_predict(doc, row) for row in x])
    mismatches = np.flatnonzero(got != expected)
    assert mismatches.size == 0, f"{mismatches.size} mismatches, first at {x[mismatches[0]]}"
    # every action the file allows shows up somewhere in the samples
    assert set(np.unique(got[got >= 0])) == {int(a) for r in doc["regressors"].values() for a in r["regressor"]}


def test_predict_qs_matches_reference(shared_case):
    _, doc, qt = shared_case
    x = sample_observations(qt, doc, 2000, seed=2)
    got = qt.predict_qs(x)
    assert got.shape == (len(x), qt.n_actions)
    expected = np.array([ref_qs(doc, row, qt.n_actions) for row in x])
    np.testing.assert_array_equal(got, expected)  # NaN positions must agree too
    assert np.isnan(got[:, qt.actions.index("WAIT")]).all()


def test_predict_matches_stratetrees(shared_case):
    """The published reader of these files (stratetrees 0.0.1, its QTree.predict)."""
    models = pytest.importorskip("stratetrees.models")
    path, doc, qt = shared_case
    assert {r["minimize"] for r in doc["regressors"].values()} == {1}  # stratetrees' default argmin
    theirs = models.QTree(str(path))
    x = sample_observations(qt, doc, N_SAMPLES, seed=3, foreign_keys=False)
    expected = np.array([int(theirs.actions[theirs.predict(row)]) for row in x])
    got, _ = qt.predict(x)
    mismatches = np.flatnonzero(got != expected)
    assert mismatches.size == 0, f"{mismatches.size} mismatches, first at {x[mismatches[0]]}"


def test_split_bounds_go_low(shared_case):
    """Exactly on a bound the low branch is taken: compare bound and bound + 1 ulp."""
    _, doc, qt = shared_case
    s = len(qt.statevars)
    tree = next(iter(doc["regressors"].values()))
    action, root = next((a, t) for a, t in tree["regressor"].items() if isinstance(t, dict))
    base = sample_observations(qt, doc, 1, seed=4, on_bounds=0.0, foreign_keys=False)[0]
    base[:s] = qt.keys[0][:s]
    on = base.copy()
    on[s + root["var"]] = root["bound"]
    above = on.copy()
    above[s + root["var"]] = np.nextafter(root["bound"], np.inf)
    col = int(action)
    q_on, q_above = qt.predict_qs(on)[col], qt.predict_qs(above)[col]
    assert q_on == ref_value(root["low"], on[s:]) and q_above == ref_value(root["high"], above[s:])


def test_description(shared_case):
    _, doc, qt = shared_case
    layout = qt.layout()
    assert [d.index for d in layout] == list(range(qt.n_features))
    assert [d.name for d in layout] == [*doc["statevars"], *doc["pointvars"]]
    assert [d.kind for d in layout] == ["statevar"] * len(doc["statevars"]) + ["pointvar"] * len(doc["pointvars"])
    low, high = qt.bounds()
    s = len(qt.statevars)
    for j, values in enumerate(split_bounds(doc)):
        if values:
            assert (low[s + j], high[s + j]) == (values[0], values[-1])
        else:
            assert (low[s + j], high[s + j]) == (-math.inf, math.inf)
    if s:
        keys = np.array(qt.keys)
        np.testing.assert_array_equal(low[:s], keys.min(axis=0))
        np.testing.assert_array_equal(high[:s], keys.max(axis=0))
    assert qt.minimize is True
    assert qt.actions == [doc["actions"][str(i)] for i in range(len(doc["actions"]))]
    assert qt.size == sum(_count(t) for r in doc["regressors"].values() for t in r["regressor"].values())


def _count(tree) -> int:
    return 1 + _count(tree["low"]) + _count(tree["high"]) if isinstance(tree, dict) else 1


# ----------------------------------------------------------------------------- the authored strategy
@pytest.fixture(scope="module")
def authored():
    return QTree.from_dict(authored_strategy())


def test_authored_choices(authored):
    qt = authored
    assert qt.minimize is False
    assert qt.actions == ["P.A->P.B { a }", "P.A->P.C { b }", "WAIT"]
    assert qt.keys == [(0, 1), (2, 0), (2, 1), (4, 1)]
    assert qt.allowed((0, 1)) == [0, 2] and qt.allowed((2, 1)) == [] and qt.allowed((9, 9)) == []
    cases = [
        ((0, 1, 0.5, 0.0), 0),    # 5 == 5.0: tie -> lowest id
        ((0, 1, 1.0, 0.0), 0),    # on the bound: low branch, still the tie
        ((0, 1, 2.0, -0.5), 0),   # 7.25 == 7.25: tie
        ((0, 1, 2.0, 0.0), 2),    # 2 < 7.25 (maximise)
        ((0, 1, 3.5, 0.0), 2),
        ((0, 1, 3.6, -9.0), 2),   # "inf" is the best value when maximising
        ((2, 0, 0.0, 0.0), 1),    # the only allowed action, even at -inf
        ((2, 1, 0.0, 0.0), -1),   # nothing allowed
        ((4, 1, 0.0, 0.0), 1),    # inf == inf: tie -> 1
        ((4, 1, 0.0, 0.25), 1),   # inf > 3
        ((4, 1, 0.0, 0.3), 2),    # 3 > -inf
        ((0, 0, 0.0, 0.0), -1),   # unknown key
        ((0.5, 1, 0.0, 0.0), -1),  # non-integer discrete value
    ]
    for obs, action in cases:
        got, _ = qt.predict(np.array(obs))
        assert got.shape == () and int(got) == action, obs
    qs = qt.predict_qs(np.array([[0, 1, 3.6, 0.0], [2, 1, 0.0, 0.0], [2, 0, 0, 0]]))
    np.testing.assert_array_equal(qs, [[2.0, np.nan, np.inf], [np.nan] * 3, [np.nan, -np.inf, np.nan]])


def test_authored_matches_reference(authored):
    doc = authored_strategy()
    x = authored_grid()
    got, _ = authored.predict(x)
    np.testing.assert_array_equal(got, [ref_predict(doc, row) for row in x])
    np.testing.assert_array_equal(authored.predict_qs(x), [ref_qs(doc, row, 3) for row in x])
    # never a disallowed action
    for row, a in zip(x, got):
        if a >= 0:
            assert a in authored.allowed(tuple(int(v) for v in row[:2]))


def test_authored_minimise_flip():
    doc = authored_strategy()
    for regressor in doc["regressors"].values():
        regressor["minimize"] = 1
    qt = QTree.from_dict(doc)
    assert qt.minimize is True
    x = authored_grid()
    np.testing.assert_array_equal(qt.predict(x)[0], [ref_predict(doc, row) for row in x])
    assert int(qt.predict([0, 1, 3.6, 0.0])[0]) == 0   # 2 < inf
    assert int(qt.predict([2, 0, 0.0, 0.0])[0]) == 1   # -inf, only choice
    doc["regressors"]["(2,0)"]["minimize"] = 0
    mixed = QTree.from_dict(doc)
    assert mixed.minimize is None and mixed.minimize_by_key[(2, 0)] is False


def test_authored_description(authored):
    low, high = authored.bounds()
    np.testing.assert_array_equal(low, [0, 0, 1.0, -0.5])
    np.testing.assert_array_equal(high, [4, 1, 3.5, 0.25])
    layout = authored.layout()
    assert [(d.kind, d.name, d.var) for d in layout] == [
        ("statevar", "P.mode", 0), ("statevar", "flag", 1), ("pointvar", "x * 2.000000", 0), ("pointvar", "y", 1)]
    assert authored.n_features == 4 and authored.n_actions == 3
    leaves = list(authored.leaves())
    assert len(leaves) == authored.n_leaves == 3 + 3 + 1 + 2 + 2
    assert {(lf.key, lf.action) for lf in leaves if math.isinf(lf.q)} == {((0, 1), 2), ((2, 0), 1), ((4, 1), 1), ((4, 1), 2)}


def test_predict_shapes(authored):
    qt = authored
    one, state = qt.predict([0, 1, 2.0, 0.0], state="ignored", episode_start=[True], deterministic=False)
    assert state is None and one.shape == () and one.dtype == np.int64
    batch, _ = qt.predict([[0, 1, 2.0, 0.0]])
    assert batch.shape == (1,)
    empty, _ = qt.predict(np.empty((0, 4)))
    assert empty.shape == (0,)
    assert qt.predict_qs([0, 1, 2.0, 0.0]).shape == (3,)
    assert qt.predict_qs(np.zeros((5, 4))).shape == (5, 3)
    for bad in ([0, 1, 2.0], np.zeros((2, 5)), np.zeros((2, 2, 4))):
        with pytest.raises(ValueError, match="expected observations of shape"):
            qt.predict(bad)


def test_no_statevars_placeholder_key():
    """UPPAAL writes "(1)" when there are no statevars: it applies to every observation."""
    doc = authored_strategy()
    doc["statevars"] = []
    doc["regressors"] = {"(1)": doc["regressors"]["(0,1)"]}
    qt = QTree.from_dict(doc)
    assert qt.n_features == 2 and [d.kind for d in qt.layout()] == ["pointvar", "pointvar"]
    assert qt.predict([[2.0, 0.0], [9.0, 0.0]])[0].tolist() == [2, 2]
    doc["regressors"] = {}
    empty = QTree.from_dict(doc)
    assert empty.predict([[2.0, 0.0]])[0].tolist() == [-1]
    assert empty.to_decision_tree().predict([[2.0, 0.0]])[0].tolist() == [-1]


def test_many_keys_lookup_paths():
    """Dense key table and its fallback (too many combinations) agree with the reference."""
    doc = authored_strategy()
    doc["statevars"] = ["a", "b", "c"]
    template = doc["regressors"]["(0,1)"]
    doc["regressors"] = {f"({i},{-i},{2 * i})": template for i in range(200)}
    doc["regressors"]["(5,-5,10)"] = doc["regressors"]["(5,-5,10)"] | {"minimize": 1}
    qt = QTree.from_dict(doc)
    assert qt._key_table is None  # 200**3 combinations: the np.unique fallback
    small = dict(doc, regressors=dict(list(doc["regressors"].items())[:20]))
    qt_small = QTree.from_dict(small)
    assert qt_small._key_table is not None
    rng = np.random.default_rng(7)
    i = rng.integers(-3, 205, size=3000).astype(float)
    x = np.column_stack([i, -i, 2 * i + (rng.random(3000) < 0.1), rng.uniform(-1, 5, 3000), rng.uniform(-1, 1, 3000)])
    for q, d in ((qt, doc), (qt_small, small)):
        np.testing.assert_array_equal(q.predict(x)[0], [ref_predict(d, row) for row in x])
