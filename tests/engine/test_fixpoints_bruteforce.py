"""Winning sets, permissive strategies and optimal values against brute-force game-tree enumeration."""
import numpy as np
import pytest

from commonupproad.engine.dp import optimize
from commonupproad.engine.explore import Limits, explore
from commonupproad.engine.fixpoint import (
    E_REACH, E_SAFETY, INCONCLUSIVE, NOT_SATISFIED, OBJECTIVES, REACH, SAFETY, SATISFIED, UNTIL, solve,
)
from toy_game import ToyGame, brute_reachable, brute_value, brute_win, brute_winning_actions

CASES = [(h, m, seed) for h in (3, 4) for m in (1, 2, 3) for seed in range(6)]


@pytest.mark.parametrize("horizon,moves,seed", CASES)
def test_layers_are_exactly_the_reachable_safe_states(horizon, moves, seed):
    game = ToyGame(horizon, moves, seed)
    graph = explore(game)
    assert graph.complete
    ref = brute_reachable(game)
    for t, layer in enumerate(graph.layers):
        assert {row.tobytes() for row in layer} == set(ref[t]), f"layer {t}"
        assert len({row.tobytes() for row in layer}) == len(layer)  # merged


@pytest.mark.parametrize("horizon,moves,seed", CASES)
@pytest.mark.parametrize("objective", sorted(OBJECTIVES))
def test_winning_sets_and_permissive_strategies(horizon, moves, seed, objective):
    game = ToyGame(horizon, moves, seed)
    graph = explore(game)
    mode = OBJECTIVES[objective]
    res = solve(graph, objective)
    assert res.verdict == (SATISFIED if brute_win(game, game.initial_state(), 0, mode) else NOT_SATISFIED)
    for t in range(horizon):
        for i, q in enumerate(graph.layers[t]):
            assert res.win[t][i] == brute_win(game, q, t, mode), (t, q)
            assert list(np.flatnonzero(res.strategy.allowed[t][i])) == brute_winning_actions(game, q, t, mode)


def test_verdicts_vary():
    """The cases above are not all one verdict (the comparison is not vacuous)."""
    seen = set()
    for h, m, seed in CASES:
        game = ToyGame(h, m, seed)
        seen.add(tuple(solve(explore(game), o).verdict for o in ("A[] safe", "A<> goal", "E<> goal")))
    assert len(seen) > 2
    assert any(v[0] == NOT_SATISFIED for v in seen)


@pytest.mark.parametrize("horizon,moves,seed", CASES[::3])
def test_optimal_values_under_safe(horizon, moves, seed):
    game = ToyGame(horizon, moves, seed)
    graph = explore(game)
    safe = solve(graph, "A[] safe")
    opt = optimize(graph, "distance", minimize=True, under=safe.strategy if safe.satisfied else None)

    def cost(q, goal):
        return 0.0 if goal else float(game.distance_to_goal(q))

    def under(q, t, a):
        return a in safe.strategy.allowed_actions(q, t)

    ref = brute_value(game, game.initial_state(), 0, cost, under if safe.satisfied else None)
    assert opt.value == pytest.approx(ref)
    # every chosen action is permitted by the safe strategy
    if safe.satisfied:
        for t in range(horizon):
            for i, a in enumerate(opt.best[t]):
                if safe.win[t][i]:
                    assert a >= 0 and safe.strategy.allowed[t][i, a]


def test_under_restricts_to_the_strategy():
    game = ToyGame(4, 2, 1)
    graph = explore(game)
    safe = solve(graph, "A[] safe")
    reach = solve(graph, "A<> goal")
    reach_safe = solve(graph, "A<> goal", under=safe.strategy)
    for t in range(4):
        assert not (reach_safe.strategy.allowed[t] & ~safe.strategy.allowed[t]).any()
        assert not (reach_safe.win[t] & ~reach.win[t]).any()


def test_state_budget_gives_inconclusive():
    game = ToyGame(4, 3, 0)
    graph = explore(game, Limits(max_states=3))
    assert not graph.complete and graph.stats.stopped_by == "state budget"
    res = solve(graph, "A[] safe")
    assert res.verdict == INCONCLUSIVE and res.strategy is None
    assert graph.stats.states >= 1


def test_time_limit_gives_inconclusive():
    graph = explore(ToyGame(4, 3, 0), Limits(time_limit=0.0))
    assert graph.stats.stopped_by == "time limit"
    assert solve(graph, "A[] safe").verdict == INCONCLUSIVE


def test_interrupt_gives_inconclusive(monkeypatch):
    game = ToyGame(4, 2, 0)
    original = game.successors
    calls = {"n": 0}

    def successors(q, t):
        calls["n"] += 1
        if calls["n"] > 1:
            raise KeyboardInterrupt
        return original(q, t)

    monkeypatch.setattr(game, "successors", successors)
    graph = explore(game)
    assert graph.stats.stopped_by == "interrupt"
    assert solve(graph, "A[] safe").verdict == INCONCLUSIVE


def test_planted_no_safe_strategy():
    game = ToyGame(3, 2, 0, wall=0)  # every move that can be pushed sideways crashes into a wall
    game.deltas = np.array([[1, 0]])  # a single action, pushed by the opponent
    game.action_names = ("go",)
    game.pits = set()
    graph = explore(game)
    assert solve(graph, "A[] safe").verdict == NOT_SATISFIED
    assert solve(graph, "E[] safe").verdict == SATISFIED  # the opponent could let it through


def test_unique_rows_matches_numpy():
    from hypothesis import given, settings
    from hypothesis import strategies as st
    from hypothesis.extra.numpy import arrays

    from commonupproad.engine.explore import unique_rows

    @settings(max_examples=60, deadline=None)
    @given(arrays(np.int64, st.tuples(st.integers(0, 200), st.integers(1, 5)),
                  elements=st.integers(-3, 3) | st.integers(-2**40, 2**40)))
    def check(rows):
        uniq, inverse = unique_rows(rows)
        assert np.array_equal(uniq[inverse], rows)
        assert len({r.tobytes() for r in uniq}) == len(uniq) == len({r.tobytes() for r in rows})

    check()
