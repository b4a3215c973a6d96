"""PermissiveTree: exact on every explored state, IO, predict/shield, determinism."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from commonupproad.engine import explore, solve
from commonupproad.game import GameModel
from commonupproad.scenario import load_task
from commonupproad.scenario.demos import DEMOS
from commonupproad.strategy.permissive import NO_ACTION, PermissiveTree, TreeError, strategy_samples

VARIANTS = {
    "replay": {},
    "nondet": {"opponents": "nondeterministic", "max_opponents": 1},
}
CASES = [(demo, variant) for demo in DEMOS for variant in VARIANTS]


@pytest.fixture(scope="module", params=CASES, ids=[f"{d}-{v}" for d, v in CASES])
def solved(request, demo_dir):
    demo, variant = request.param
    task = load_task(demo_dir[demo])
    game = GameModel(task, DEMOS[demo].options().with_(horizon=4, **VARIANTS[variant]))
    graph = explore(game)
    result = solve(graph, "A[] safe")
    assert result.satisfied
    tree = PermissiveTree.from_strategy(result.strategy, game)
    return game, result.strategy, tree


def test_layout_names(solved):
    game, strategy, tree = solved
    assert tree.feature_names == ("t",) + tuple(game.state_labels)
    assert tree.action_names == tuple(game.action_names)
    assert tree.n_features == 1 + game.dim and tree.n_actions == game.n_actions
    assert tree.size == len(tree.feature) == 2 * tree.n_leaves - 1
    assert tree.depth <= 128


def test_exact_on_every_explored_state(solved):
    game, strategy, tree = solved
    assert len(strategy.layers) == game.horizon + 1
    for t, layer in enumerate(strategy.layers):
        obs = np.column_stack([np.full(len(layer), t), layer])
        got = tree.allowed_actions(obs)
        want = strategy.allowed[t] if t < len(strategy.allowed) else np.zeros((len(layer), game.n_actions), bool)
        assert got.shape == want.shape
        assert np.array_equal(got, want), f"layer {t}: {int((got != want).any(axis=1).sum())} states differ"


def test_agrees_with_strategy_lookup(solved):
    """The public per-state API of the engine strategy, on a sample of states of every layer."""
    game, strategy, tree = solved
    rng = np.random.default_rng(0)
    for t, layer in enumerate(strategy.layers):
        for i in rng.choice(len(layer), size=min(len(layer), 50), replace=False):
            q = layer[i]
            obs = np.concatenate([[t], q])
            assert np.array_equal(np.flatnonzero(tree.allowed_actions(obs)), strategy.allowed_actions(q, t))


def test_single_and_batch_shapes(solved):
    game, strategy, tree = solved
    obs, masks = strategy_samples(strategy)
    assert tree.allowed_actions(obs[0]).shape == (game.n_actions,)
    assert tree.allowed_actions(obs[:3]).shape == (3, game.n_actions)
    assert tree.allowed_actions(obs[:3].astype(np.float32)).shape == (3, game.n_actions)
    act, state = tree.predict(obs[0])
    assert np.ndim(act) == 0 and state is None
    with pytest.raises(ValueError):
        tree.allowed_actions(obs[:, :-1])


def test_save_load_round_trip(solved, tmp_path):
    game, strategy, tree = solved
    path = tree.save(tmp_path / "tree.json")
    back = PermissiveTree.load(path)
    assert back == tree
    assert back.size == tree.size and back.depth == tree.depth and back.meta == tree.meta
    obs, _ = strategy_samples(strategy)
    assert np.array_equal(back.allowed_actions(obs), tree.allowed_actions(obs))


def test_predict_returns_lowest_permitted_action(solved):
    game, strategy, tree = solved
    obs, masks = strategy_samples(strategy)
    act, _ = tree.predict(obs)
    some = masks.any(axis=1)
    assert some.any() and (~some).any()  # the horizon layer permits nothing
    assert np.array_equal(act[some], masks[some].argmax(axis=1))
    assert masks[np.flatnonzero(some), act[some]].all()
    assert (act[~some] == NO_ACTION).all()
    # single observations agree with the batch
    for i in np.linspace(0, len(obs) - 1, 20).astype(int):
        assert int(tree.predict(obs[i])[0]) == act[i]


def test_shield_keeps_allowed_and_replaces_disallowed(solved):
    game, strategy, tree = solved
    obs, masks = strategy_samples(strategy)
    keep = masks.any(axis=1)
    obs, masks = obs[keep], masks[keep]
    lowest = masks.argmax(axis=1)
    for a in range(game.n_actions):
        out = tree.shield(obs, np.full(len(obs), a))
        assert np.array_equal(out, np.where(masks[:, a], a, lowest))
        assert masks[np.arange(len(obs)), out].all()
    # ids outside the action space are replaced too; single observation gives a scalar
    assert np.array_equal(tree.shield(obs, np.full(len(obs), -1)), lowest)
    assert np.array_equal(tree.shield(obs, np.full(len(obs), game.n_actions)), lowest)
    i = int(np.flatnonzero(~masks.all(axis=1))[0]) if (~masks.all(axis=1)).any() else 0
    bad = int(np.flatnonzero(~masks[i])[0]) if (~masks[i]).any() else int(lowest[i])
    assert int(tree.shield(obs[i], bad)) == (bad if masks[i, bad] else lowest[i])


def test_from_strategy_is_deterministic(solved):
    game, strategy, tree = solved
    assert PermissiveTree.from_strategy(strategy, game) == tree
    obs, masks = strategy_samples(strategy)
    perm = np.random.default_rng(1).permutation(len(obs))
    shuffled = PermissiveTree.fit(obs[perm], masks[perm], tree.feature_names, tree.action_names)
    assert shuffled == tree


def test_without_horizon_layer(solved):
    game, strategy, tree = solved
    small = PermissiveTree.from_strategy(strategy, game, include_horizon=False)
    obs, masks = strategy_samples(strategy, include_horizon=False)
    assert np.array_equal(small.allowed_actions(obs), masks)


# ------------------------------------------------------------ synthetic data
@st.composite
def labelled_points(draw):
    n_features = draw(st.integers(1, 4))
    n_actions = draw(st.integers(1, 5))
    n = draw(st.integers(1, 60))
    rows = draw(st.lists(st.tuples(*[st.integers(-6, 6)] * n_features), min_size=n, max_size=n, unique=True))
    labels = draw(st.lists(st.integers(0, 2 ** n_actions - 1), min_size=n, max_size=n))
    x = np.array(rows, dtype=np.int64).reshape(n, n_features)
    masks = ((np.array(labels)[:, None] >> np.arange(n_actions)[None, :]) & 1).astype(bool)
    seed = draw(st.integers(0, 2 ** 31 - 1))
    return x, masks, seed


@settings(max_examples=60, deadline=None)
@given(labelled_points())
def test_fit_is_exact_and_order_independent(data):
    x, masks, seed = data
    tree = PermissiveTree.fit(x, masks)
    assert np.array_equal(tree.allowed_actions(x), masks)
    assert PermissiveTree.fit(x, masks) == tree
    perm = np.random.default_rng(seed).permutation(len(x))
    assert PermissiveTree.fit(x[perm], masks[perm]) == tree
    # thresholds lie halfway between two integers
    inner = tree.feature >= 0
    assert np.array_equal(2 * tree.threshold[inner], np.round(2 * tree.threshold[inner]))
    assert PermissiveTree.from_dict(tree.to_dict()) == tree


def test_conflicting_labels_raise():
    x = np.array([[0, 1], [0, 1], [2, 3]])
    masks = np.array([[True, False], [False, True], [True, True]])
    with pytest.raises(TreeError):
        PermissiveTree.fit(x, masks)
    # duplicates with the same label are fine
    tree = PermissiveTree.fit(x[[0, 0, 2]], masks[[0, 0, 2]])
    assert np.array_equal(tree.allowed_actions(x[[0, 2]]), masks[[0, 2]])


def test_depth_cap_raises_instead_of_losing_exactness():
    x = np.array([[0, 0], [0, 1], [1, 0], [1, 1]])
    masks = np.array([[True], [False], [False], [True]])  # XOR needs depth 2
    with pytest.raises(TreeError):
        PermissiveTree.fit(x, masks, max_depth=1)
    assert PermissiveTree.fit(x, masks, max_depth=2).depth == 2


def test_non_integer_observations_rejected():
    with pytest.raises(ValueError):
        PermissiveTree.fit(np.array([[0.5], [1.0]]), np.array([[True], [False]]))


def test_single_label_is_one_leaf():
    x = np.arange(10).reshape(5, 2)
    tree = PermissiveTree.fit(x, np.ones((5, 3), bool))
    assert tree.size == 1 and tree.depth == 0
    assert tree.allowed_actions(np.array([100.0, -100.0])).all()
