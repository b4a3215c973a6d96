"""Post-verification of learned strategies, the relearning loop, and verified learning on ZAM_Ramp (h 10, 15)."""
from __future__ import annotations

import numpy as np
import pytest

from commonupproad.engine import explore, solve
from commonupproad.engine.explore import UNSAFE
from commonupproad.engine.fixpoint import NOT_SATISFIED, SATISFIED
from commonupproad.engine.learn import LearningOptions, learn
from commonupproad.engine.simulate import simulate
from commonupproad.engine.verified_learning import LearningRound, verified_learning, verify_learned
from commonupproad.engine.verify import qtree_masks, shield_masks, verify_under
from commonupproad.strategy.qtree import QTree

from conftest import SHARED, SHARED_REASON
from learn_games import LaneKeepingGame, experiment2_start, ramp_start

RAMP = SHARED / "scenarios" / "paper" / "ZAM_Ramp-1_1-T-1.xml"


def planted_qtree(game, favourite: int) -> QTree:
    """A QTree that always prefers action ``favourite`` (Q 0, the others Q 1)."""
    trees = {str(a): 0.0 if a == favourite else 1.0 for a in range(game.n_actions)}
    return QTree.from_dict({
        "version": 1.0, "type": "state->regressor", "representation": "map",
        "actions": {str(a): n for a, n in enumerate(game.action_names)}, "statevars": ["t"],
        "pointvars": list(game.state_labels), "locationnames": {},
        "regressors": {f"({t})": {"type": "act->point->val", "representation": "simpletree", "minimize": 1,
                                  "regressor": trees} for t in range(game.horizon)}})


def test_verification_catches_a_planted_unsafe_strategy():
    game = LaneKeepingGame(horizon=5, wall=2)
    graph = explore(game)
    up = planted_qtree(game, favourite=2)  # always steer up: the gusts push it over the wall
    masks = qtree_masks(graph, up)
    assert all((m.sum(axis=1) == 1).all() for m in masks) and all(m[:, 2].all() for m in masks)
    res = verify_under(graph, masks, "A[] safe")
    assert res.verdict == NOT_SATISFIED
    trace = res.counterexample
    assert trace and trace[0][0] == 0
    # replay the counterexample: it follows the strategy and ends with an unsafe transition
    i = 0
    for t, (state, action, move) in enumerate(trace):
        assert state == i and action == 2
        code = int(graph.succ[t][state, action, move])
        if code == UNSAFE:
            break
        i = code
    else:
        pytest.fail("the counterexample does not end unsafe")
    assert graph.game.successors(graph.layers[t][state], t).unsafe[0, action, move]
    # never steering drifts over the wall too (three gusts up); under the safety shield both are safe
    assert verify_under(graph, qtree_masks(graph, planted_qtree(game, 1)), "A[] safe").verdict == NOT_SATISFIED
    shielded = qtree_masks(graph, up, shield=solve(graph, "A[] safe").strategy)
    assert verify_under(graph, shielded, "A[] safe").verdict == SATISFIED


def test_verified_learning_relearns_until_safe_and_goal():
    game = LaneKeepingGame(horizon=5, wall=2, goal_x=5)  # x grows 1-2 per period: the goal is certain if safe
    opts = LearningOptions(seed=0, good_runs=20, total_runs=20, max_iterations=4)
    out = verified_learning(game, options=opts, max_rounds=6, growth=2.0)
    assert out.verdict == SATISFIED and len(out.rounds) > 1  # the first rounds' strategies fail verification
    assert all(isinstance(r, LearningRound) for r in out.rounds)
    assert [r.total_runs for r in out.rounds] == [20 * 2 ** i for i in range(len(out.rounds))]
    last = out.rounds[-1]
    assert last.verified and last.safe_counterexample is None and last.goal_counterexample is None
    assert all(not r.verified for r in out.rounds[:-1])
    for r in out.rounds[:-1]:  # failed rounds carry a counterexample
        assert r.safe_counterexample or r.goal_counterexample
    safe, goal = verify_learned(out.graph, out.strategy)
    assert safe.verdict == goal.verdict == SATISFIED
    assert out.goal_achievable


def test_verified_learning_stops_once_safe_when_the_goal_cannot_be_guaranteed():
    game = LaneKeepingGame(horizon=4, wall=3)  # the goal (x >= 10**6) is out of reach
    graph = explore(game)
    safe = solve(graph, "A[] safe").strategy
    out = verified_learning(game, shield=safe, options=LearningOptions(seed=0, max_iterations=3), max_rounds=4,
                            graph=graph)
    assert not out.goal_achievable and out.verdict == NOT_SATISFIED
    assert len(out.rounds) == 1 and out.rounds[0].safe == SATISFIED and out.rounds[0].goal == NOT_SATISFIED


def test_shield_masks_by_lookup_on_another_exploration():
    game = LaneKeepingGame(horizon=4, wall=2)
    g1, g2 = explore(game), explore(game)
    safe = solve(g1, "A[] safe").strategy
    looked_up = shield_masks(g2, safe)
    for t in range(game.horizon):
        for i, q in enumerate(g2.layers[t]):
            np.testing.assert_array_equal(looked_up[t][i], safe.allowed[t][g1.index_of(t, q)])
    assert shield_masks(g1, safe)[1] is safe.allowed[1]


def _ramp_game(start, horizon):
    from commonupproad.game.timed_game import TimedGame
    from commonupproad.scenario import load_task

    task = load_task(RAMP)
    return TimedGame.from_task(task, "paper", horizon=horizon, initial=start(task, horizon))


@pytest.mark.skipif(not RAMP.exists(), reason=SHARED_REASON)
@pytest.mark.parametrize("horizon", [10, 15])
def test_ramp_verified_learning(horizon):
    """Shielded learning never violates safety in simulation; verified learning reaches a verified
    goal-reaching strategy where the exact solution says the goal can be guaranteed."""
    for start in (lambda task, h: ramp_start(task), experiment2_start):
        game = _ramp_game(start, horizon)
        graph = explore(game)
        safe = solve(graph, "A[] safe")
        assert safe.satisfied
        reachable = solve(graph, "A<> goal", under=safe.strategy).satisfied
        shielded = learn(game, shield=safe.strategy, options=LearningOptions(seed=0, max_iterations=10))
        sim = simulate(game, shielded, runs=200, seed=1)
        assert not sim.unsafe.any()
        assert verify_learned(graph, shielded)[0].verdict == SATISFIED
        if reachable:
            out = verified_learning(game, options=LearningOptions(seed=0, max_iterations=10), max_rounds=4,
                                    graph=graph)
            assert out.verdict == SATISFIED, [r.to_dict() for r in out.rounds]
            assert not simulate(game, out.strategy, runs=50, seed=2).unsafe.any()
