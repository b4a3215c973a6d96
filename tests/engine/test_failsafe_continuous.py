"""The fail-safe check in a continuous-time game: also between the braking samples, never weaker."""
from __future__ import annotations

import math

import numpy as np

from commonupproad.engine import Limits, explore
from commonupproad.engine.failsafe import FailSafe
from commonupproad.game import GameModel
from commonupproad.game.options import preset
from commonupproad.scenario import load_task
from commonupproad.scenario.demos import DEMOS


def test_continuous_fail_safe_is_at_least_as_strict(tmp_path):
    task = load_task(DEMOS["crossing"].write(tmp_path))
    opts = preset("default", period_steps=5, horizon=4)
    gs, gc = GameModel(task, opts.with_(time="sampled")), GameModel(task, opts.with_(time="continuous"))
    fs, fc = FailSafe(gs), FailSafe(gc)
    assert fc.continuous and not fs.continuous
    graph = explore(gc, Limits(max_states=20_000))
    for t in range(1, len(graph.layers)):
        layer = graph.layers[t]
        ts = gc.time_step(t)
        ok_s, ok_c = fs.check_fixed(layer, ts), fc.check_fixed(layer, ts)
        assert np.all(~ok_c | ok_s)
    # at the start the ego can still brake in time; driving on at 15 m/s it cannot brake from step 20
    real = gc.ego_real(gc.initial_state())[None, :]
    assert fc.check(real, gc.t0)[0]


def _drive_on(task, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """The crossing demo's ego driving on at its speed: (time steps 0..n, real KS centre states (n + 1, 5))."""
    s0 = task.ego.initial_state
    t = np.arange(n_steps + 1)
    x = s0.position[0] + s0.velocity * task.dt * t * np.cos(s0.orientation)
    y = s0.position[1] + s0.velocity * task.dt * t * np.sin(s0.orientation)
    states = np.column_stack([x, y, np.zeros_like(x), np.full_like(x, s0.velocity), np.full_like(x, s0.orientation)])
    return s0.time_step + t, states


def test_committed_trajectory_is_checked_between_its_samples(tmp_path):
    """A committed trajectory clear of every obstacle at its samples but not between two of them: the final check
    of a continuous-time game refuses it (naming the car and the interval), a sampled one passes it, and the
    shapely dense check confirms the collision between those two steps."""
    from commonupproad.commonroad.dense_check import dense_violations
    from commonupproad.scenario.demos import CROSSING_STEP

    task = load_task(DEMOS["crossing"].write(tmp_path))
    opts = preset("default", period_steps=5, horizon=10)
    fs = FailSafe(GameModel(task, opts.with_(time="sampled")))
    fc = FailSafe(GameModel(task, opts.with_(time="continuous")))
    steps, states = _drive_on(task, 40)
    car = task.dynamic_obstacles[0].id
    held = np.zeros((len(states) - 1, 2))
    assert fs.first_violation(states[1:], steps[1:], start=states[0], inputs=held) is None
    assert fc.first_violation(states[1:], steps[1:]) is None  # without the start state: the samples only
    bad = fc.first_violation(states[1:], steps[1:], start=states[0], inputs=held)
    assert bad is not None
    assert bad[0] == CROSSING_STEP + 1
    assert f"between time steps {CROSSING_STEP} and {CROSSING_STEP + 1}" in bad[1] and f"obstacle {car}" in bad[1]
    # the largest inputs by default: never weaker than the held ones
    assert fc.first_violation(states[1:], steps[1:], start=states[0]) == bad
    dense = dense_violations(task, steps, states[:, [0, 1, 4]], substeps=20)
    assert dense and CROSSING_STEP < dense[0].time < CROSSING_STEP + 1 and dense[0].obstacle_id == car
    # the same trajectory stopping before the crossing is accepted between its samples too
    assert fc.first_violation(states[1:CROSSING_STEP - 3], steps[1:CROSSING_STEP - 3], start=states[0],
                              inputs=held[:CROSSING_STEP - 4]) is None


def test_committed_trajectory_leaving_the_road_between_samples(tmp_path):
    """Cutting the crossing's corner: both samples on the road (inside the junction's lanelets), the swept area
    between them off it."""
    task = load_task(DEMOS["crossing"].write(tmp_path))
    fc = FailSafe(GameModel(task, preset("default", period_steps=5, horizon=10).with_(time="continuous")))
    w = 3.5
    # from the eastbound road's west arm, turning north: a pose on lanelet 4 and one on lanelet 2 (the
    # junction) with the corner of the road between them
    a = np.array([[-3.0, w / 2, 0.0, 0.0, 0.0]])
    b = np.array([[w / 2, 4.5, 0.0, 0.0, math.pi / 2]])
    pred = fc.predicates
    for s in (a, b):
        assert not pred.offroad(pred.corners(s[:, 0], s[:, 1], s[:, 4]))[0]
    bad = fc.first_violation(b, np.array([6]), start=a[0], inputs=np.zeros((1, 2)))
    assert bad == (6, "between time steps 5 and 6 the ego's swept area leaves the drivable area")
