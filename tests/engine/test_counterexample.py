"""no_safe_plan explains itself: the game's counterexample names the time step by which every action sequence is
defeated and the obstacle that defeats the longest-lasting ones, checked against a brute force over every action
sequence with shapely."""
from __future__ import annotations

import math

import numpy as np
import shapely

from commonupproad.engine.counterexample import counterexample
from commonupproad.engine.single_horizon import NO_SAFE_PLAN, synthesize
from commonupproad.game.options import preset
from commonupproad.game.timed_game import TimedGame
from commonupproad.scenario import load_task

from receding_roads import follower_road


def _boxed_in(tmp_path, wall_x: float = 70.0, follower_v: float = 22.0):
    """One lane: the ego at x=30 with 10 m/s between a wall ahead and a faster car from behind."""
    return load_task(follower_road(tmp_path / "boxed.xml", lanes=1, ego_x=30.0, v0=10.0, follower_v=follower_v,
                                   wall_x=wall_x))


def _rect(x, y, th, length, width):
    c, s = math.cos(th), math.sin(th)
    hl, hw = length / 2, width / 2
    return shapely.Polygon([(x + c * dx - s * dy, y + s * dx + c * dy)
                            for dx, dy in ((hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw))])


def _brute_force(game: TimedGame) -> tuple[int, set[str]]:
    """Every action sequence played from the root (depth first), each sub-step checked with shapely: the ego's
    rectangle outside the drivable area or within the safety margin of an obstacle's occupancy.  Returns the latest
    first violation over all sequences and what the sequences violating there meet."""
    task = game.task
    veh = task.ego.vehicle
    area = task.road.drivable_area.buffer(1e-6)
    margin = game.options.safety_margin
    static = {o.id for o in task.static_obstacles}
    best = [-1, set()]

    def violation(x, y, th, ts):
        ego = _rect(x, y, th, veh.length, veh.width)
        what = set()
        if not area.covers(ego):
            what.add("the road edge")
        for o in list(task.static_obstacles) + list(task.dynamic_obstacles):
            occ = o.shape if o.id in static else o.occupancy_at(ts)
            if occ is not None and shapely.distance(ego, occ.to_shapely()) <= margin + 1e-9:
                what.add(f"static obstacle {o.id}" if o.id in static else f"obstacle {o.id}")
        return what

    def play(q, t):
        assert t < game.horizon, "a sequence survives the horizon: the game has a safe plan"
        tr = game.successors(q[None, :], t, keep_sub=True)
        for a in np.flatnonzero(tr.allowed[0]):
            sub = tr.sub[0, a, 0]
            for j in range(game.k):
                ts = game.time_step(t) + j + 1
                x, y, th, _ = (float(v[0]) for v in game.dynamics.pose(sub[j: j + 1]))
                what = violation(x, y, th, ts)
                if what:
                    if ts > best[0]:
                        best[0], best[1] = ts, set(what)
                    elif ts == best[0]:
                        best[1] |= what
                    break
            else:
                play(tr.nxt[0, a, 0], t + 1)

    play(game.initial_state(), 0)
    return best[0], best[1]


def test_counterexample_is_the_latest_defeat_of_every_action_sequence(tmp_path):
    task = _boxed_in(tmp_path)
    follower = task.dynamic_obstacles[0].id
    wall = task.static_obstacles[0].id
    game = TimedGame(task, preset("default", horizon=5, time="sampled"))
    plan = synthesize(game)
    assert plan.verdict == NO_SAFE_PLAN
    cex = counterexample(plan.graph)
    step, what = _brute_force(game)
    assert cex is not None and not cex.terminal and not cex.between_time_steps
    assert cex.time_step == step and set(cex.defeated_by) == what
    # the car from behind (22 m/s against the ego's 10 m/s and +2 m/s^2) defeats the longest-lasting sequences
    # before any reaches the wall
    assert what == {f"obstacle {follower}"} and cex.obstacle_ids == (follower,)
    assert f"static obstacle {wall}" not in cex.summary and f"time step {step}" in cex.summary
    # one longest-lasting sequence, replayed: safe up to its last action, which meets the car at that step
    assert len(cex.actions) == cex.layer + 1


def test_moving_the_wall_closer_makes_it_the_defeat(tmp_path):
    # 11.25 m to the wall at 10 m/s and -3 m/s^2 (16.7 m to stop); the car behind no faster than the ego
    task = _boxed_in(tmp_path, wall_x=44.0, follower_v=10.0)
    wall = task.static_obstacles[0].id
    game = TimedGame(task, preset("default", horizon=5, time="sampled"))
    plan = synthesize(game)
    assert plan.verdict == NO_SAFE_PLAN
    cex = counterexample(plan.graph)
    step, what = _brute_force(game)
    assert cex.time_step == step and set(cex.defeated_by) == what
    assert what == {f"static obstacle {wall}"} and cex.obstacle_ids == (wall,)


def test_continuous_counterexample_is_between_time_steps_and_never_later(tmp_path):
    task = _boxed_in(tmp_path)
    follower = task.dynamic_obstacles[0].id
    sampled = counterexample(synthesize(TimedGame(task, preset("default", horizon=5, time="sampled"))).graph)
    cont = counterexample(synthesize(TimedGame(task, preset("default", horizon=5, time="continuous"))).graph)
    assert cont.between_time_steps and cont.time_step <= sampled.time_step
    assert cont.obstacle_ids == (follower,)
    assert f"between time steps {cont.time_step - 1} and {cont.time_step}" in cont.summary


def test_no_counterexample_when_a_safe_plan_exists(tmp_path):
    task = _boxed_in(tmp_path, wall_x=150.0, follower_v=10.0)
    plan = synthesize(TimedGame(task, preset("default", horizon=4)))
    assert plan.verdict != NO_SAFE_PLAN and counterexample(plan.graph) is None


def test_receding_no_safe_plan_carries_the_counterexample(tmp_path):
    from commonupproad.engine.receding import plan_receding
    from commonupproad.engine.verdict import Verdict

    task = _boxed_in(tmp_path)
    follower = task.dynamic_obstacles[0].id
    plan = plan_receding(task, route=None)
    assert plan.verdict == Verdict.NO_SAFE_PLAN
    e = plan.explanation
    cex = e["counterexample"]
    assert cex is not None and cex["obstacle_ids"] == [follower] and cex["time_step"] > e["time_step"]
    assert e["other_periods_tried"] is False and "no other period was tried" in e["summary"]
    assert cex["summary"] in e["summary"] and e["summary"] in plan.notes
    # every fail-safe manoeuvre from the start is defeated no later than the counterexample's step
    assert all(d["time_step"] is None or d["time_step"] <= cex["time_step"] for d in e["defeated_by"])
