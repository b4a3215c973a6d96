"""The fail-safe library's lane manoeuvres rolled out and checked in chunks of time steps: the same verdicts, and
the same samples, as whole rollouts checked step by step."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from commonupproad.dynamics.ks import ks_bounds
from commonupproad.engine import Limits, explore
from commonupproad.engine._failsafe_kernels import follow_chunk, follow_rollout, lane_start, track_chunk, track_rollout
from commonupproad.engine import failsafe
from commonupproad.engine.failsafe import MANOEUVRES, FailSafe
from commonupproad.game import GameModel
from commonupproad.game.options import preset
from commonupproad.scenario import load_task
from commonupproad.scenario.demos import DEMOS

from receding_roads import follower_road, queue_road
from test_failsafe import _params


def whole_rollout_kinds(fs: FailSafe, real: np.ndarray, time_step: int) -> np.ndarray:
    """The first safe manoeuvre per state, each manoeuvre rolled out over all its steps and then checked."""
    kind = np.full(len(real), -1, dtype=np.int64)
    for k, name in enumerate(fs.manoeuvres):
        rows = np.flatnonzero(kind < 0)
        if len(rows) == 0:
            break
        r, samples, stop, friction = fs.rollout_kind(name, real[rows], time_step, rows)
        if len(r):
            ok = fs._safe_samples(samples, stop, friction, time_step, real[r], name)
            kind[r[ok & (kind[r] < 0)]] = k
    return kind


def _states(game, rng, count: int) -> np.ndarray:
    """States the game explores, and the same moved and re-timed at random: some safe, some failing early."""
    graph = explore(game, Limits(max_states=4000))
    layers = [layer for layer in graph.layers[1:] if len(layer)]
    real = np.vstack([game.ego_real(layer) for layer in layers])
    real = real[rng.choice(len(real), size=min(count, len(real)), replace=False)]
    moved = real.copy()
    moved[:, 0] += rng.uniform(-15.0, 15.0, len(moved))
    moved[:, 1] += rng.uniform(-1.0, 1.0, len(moved))
    moved[:, 3] = np.clip(moved[:, 3] * rng.uniform(0.0, 1.6, len(moved)), 0.0, 30.0)
    moved[rng.random(len(moved)) < 0.1, 3] = 0.0
    return np.vstack([real, moved])


@pytest.mark.parametrize("chunks", [None, (1,), (3, 7)])
@pytest.mark.parametrize("time", ["sampled", "continuous"])
@pytest.mark.parametrize("road", ["crossing", "follower", "queue"])
@settings(max_examples=3, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_chunked_verdicts_equal_whole_rollouts(tmp_path_factory, road, time, chunks, seed):
    tmp = tmp_path_factory.mktemp(road)
    if road == "crossing":
        path = DEMOS["crossing"].write(tmp)
    elif road == "follower":
        path = follower_road(tmp / "f.xml", lanes=2, ego_x=30.0, v0=12.0, follower_x=8.0, follower_v=15.0)
    else:
        path = queue_road(tmp / "q.xml")
    task = load_task(path)
    game = GameModel(task, preset("default", period_steps=5, horizon=3).with_(time=time))
    fs = FailSafe(game, manoeuvres=MANOEUVRES)
    rng = np.random.default_rng(seed)
    real = _states(game, rng, 150)
    with pytest.MonkeyPatch.context() as mp:
        if chunks is not None:  # chunk boundaries at every step, or at uneven ones
            mp.setattr(failsafe, "ROLLOUT_CHUNKS", chunks)
        for ts in sorted({int(game.t0), int(rng.integers(0, 40))}):
            ok, kind = fs.check_kinds(real, ts)
            assert kind.tolist() == whole_rollout_kinds(fs, real, ts).tolist()
            assert ok.tolist() == (kind >= 0).tolist()


@settings(max_examples=10, deadline=None)
@given(cuts=st.lists(st.integers(1, 25), min_size=1, max_size=6), decel=st.sampled_from([0.0, 3.0, 8.0]),
       v=st.floats(0.0, 20.0))
def test_track_and_follow_chunks_give_the_whole_rollout(cuts, decel, v):
    p = _params()
    bounds = ks_bounds(p)
    lane = np.column_stack([np.arange(0.0, 300.0, 1.0), 0.5 * np.sin(np.arange(300) / 20.0)])
    off = np.array([0, len(lane)])
    states = np.array([[5.0, 0.4, 0.02, v, 0.05], [10.0, -0.6, -0.01, 0.5 * v, -0.1]])
    ln = np.array([0, 0])
    n = int(sum(cuts))
    whole, stop, fr = track_rollout(states, ln, lane, off, decel, 0.1, n, 4, p.b, bounds, 1.0, 6.0)
    rear, vertex = lane_start(states, ln, lane, off, p.b)
    parts, fr2, stop2 = [], np.ones(2, dtype=bool), np.full(2, n)
    j0 = 0
    for m in cuts:
        out, st_, f = track_chunk(rear, vertex, ln, lane, off, decel, 0.1, m, 4, p.b, bounds, 1.0, 6.0)
        parts.append(out)
        fr2 &= f
        stop2 = np.where((st_ >= 0) & (stop2 == n), j0 + st_, stop2)
        j0 += m
    assert np.array_equal(np.concatenate(parts, axis=1), whole)
    assert stop2.tolist() == stop.tolist() and fr2.tolist() == fr.tolist()
    # following the traffic: a leader ahead in the lane, slower
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(lane, axis=0).T))])
    vmax = np.full(len(lane), 30.0)
    steps = np.arange(n + 1)
    offsets = np.arange(len(steps) + 1, dtype=np.int64)
    polys = np.zeros((len(steps), 4, 2))
    cx = 40.0 + 5.0 * 0.1 * steps
    for t in range(len(steps)):
        polys[t] = [[cx[t] - 2.2, -0.9], [cx[t] + 2.2, -0.9], [cx[t] + 2.2, 0.9], [cx[t] - 2.2, 0.9]]
    counts = np.full(len(steps), 4, dtype=np.int64)
    centres = np.column_stack([cx, np.zeros(len(steps))])
    radii = np.full(len(steps), 2.4)
    vel = np.column_stack([np.full(len(steps), 5.0), np.zeros(len(steps))])
    row_of = np.arange(len(steps), dtype=np.int64)
    args = (arc, vmax, np.array([False]), row_of, 0, offsets, polys, counts, centres, radii, vel, 0.1)
    tail = (4, p.b, bounds, 1.0, 6.0, 2.5, 3.0, 1.0, 2.0, 5.0, 8.0, 4.5, 1.8, 0.3)
    whole, _, fr = follow_rollout(states, 0, ln, lane, off, *args[:-1], 0.1, n, *tail)
    rear, vertex = lane_start(states, ln, lane, off, p.b)
    parts, fr2, j0 = [], np.ones(2, dtype=bool), 0
    for m in cuts:
        out, _, f = follow_chunk(rear, vertex, j0, ln, lane, off, *args, m, *tail)
        parts.append(out)
        fr2 &= f
        j0 += m
    assert np.array_equal(np.concatenate(parts, axis=1), whole)
    assert fr2.tolist() == fr.tolist()
