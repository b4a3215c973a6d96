"""Differential test of the general UPPAAL export: the model's functions, run by our evaluator of UPPAAL's
declaration language, against the engine on sampled states.

* ``offroad_now`` / ``collide_now`` / ``goal_now`` against ``TimedGame.check_states`` on states spread over
  the road (positions, headings, speeds, opponents' progress; a third near the goal with its time, speed
  and heading), and on explored states;
* ``can_act(a)`` and ``step(a)`` (after ``set_move(m)``) against ``TimedGame.successors``: the guard, the
  fixed-point successor (bit-exact) and the period's flags ``off``/``collided``/``reached``/``reached_safe``.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

evaluate = pytest.importorskip("commonupproad.uppaal.evaluate")

from commonupproad.game import GameModel  # noqa: E402
from commonupproad.scenario.demos import DEMOS  # noqa: E402
from commonupproad.scenario.loader import load_task  # noqa: E402
from commonupproad.uppaal.export import export_uppaal  # noqa: E402

SHARED = Path(__file__).resolve().parents[2].parent / "shared"
PAPER_DIR = SHARED / "scenarios" / "paper"
PAPER_NAMES = ("ZAM_Over-1_1.xml", "DEU_Muc-3_1_T-1.xml")


# ------------------------------------------------------------------------------------------- sampling
def _heading_index(game) -> int:
    return 4 if game.dynamics.kind == "ks" else 2


def spread_states(game, n: int, rng) -> list[tuple[np.ndarray, int]]:
    """(state, t) pairs over the road's bounds; every third near the goal, inside its time, speed and
    heading intervals when it has them."""
    q0 = game.initial_state()
    res = game.dynamics.resolution()
    bx0, by0, bx1, by1 = (float(v) for v in game.predicates.road.bounds)
    area = game.task.goal.position_area
    goals = game.task.goal.states
    hi = _heading_index(game)
    out = []
    for i in range(n):
        q = q0.copy()
        t = int(rng.integers(0, game.horizon + 1))
        x, y = rng.uniform(bx0, bx1), rng.uniform(by0, by1)
        th = rng.uniform(-np.pi, np.pi)
        v = rng.uniform(0.0, 15.0)
        if i % 3 == 0:
            g = goals[int(rng.integers(len(goals)))]
            if area is not None:
                gx0, gy0, gx1, gy1 = area.bounds
                x, y = rng.uniform(gx0 - 1.0, gx1 + 1.0), rng.uniform(gy0 - 1.0, gy1 + 1.0)
            ts = [s for s in range(int(np.ceil(g.time_step.start)), int(np.floor(g.time_step.end)) + 1)
                  if (s - game.t0) % game.k == 0 and 0 <= (s - game.t0) // game.k <= game.horizon]
            if ts:
                t = (ts[int(rng.integers(len(ts)))] - game.t0) // game.k
            if g.velocity is not None:
                v = rng.uniform(g.velocity.start, min(g.velocity.end, g.velocity.start + 20.0))
            if g.orientation is not None:
                th = rng.uniform(g.orientation.start, g.orientation.end)
        q[0], q[1] = int(round(x / res[0])), int(round(y / res[1]))
        q[hi] = int(round(th / res[hi]))
        q[3] = int(round(v / res[3]))
        d = game.dynamics.dim
        for o in range(game.opponents.count):
            q[d + 2 * o] = int(rng.integers(0, 6000))
            q[d + 2 * o + 1] = int(rng.integers(0, 1500))
        out.append((q, t))
    return out


def explored_states(game, rng, per_layer: int = 4) -> list[tuple[np.ndarray, int]]:
    """States the engine reaches (a few per layer) and small perturbations of them."""
    layer = game.initial_state()[None, :]
    out = [(layer[0], 0)]
    for t in range(game.horizon - 1):
        tr = game.successors(layer, t)
        ok = tr.allowed[:, :, None] & ~tr.unsafe
        nxt = np.unique(tr.nxt[ok], axis=0)
        if len(nxt) == 0:
            break
        pick = nxt[rng.choice(len(nxt), min(len(nxt), per_layer), replace=False)]
        jitter = rng.integers(-40, 41, size=pick.shape) * (rng.random(pick.shape) < 0.5)
        out += [(s, t + 1) for s in pick] + [(s, t + 1) for s in pick + jitter]
        layer = nxt[rng.choice(len(nxt), min(len(nxt), 20), replace=False)]
    return out


# ------------------------------------------------------------------------------------------ comparison
def _set(ev, q, t) -> None:
    ev.set("q", [int(v) for v in q])
    ev.set("t", int(t))
    ev.set("blocked", False)


def _engine_now(game, samples) -> list[tuple[bool, bool, bool]]:
    """TimedGame.check_states of every sample, one batch per game time."""
    out: list = [None] * len(samples)
    for t in sorted({t for _, t in samples}):
        idx = [i for i, (_, ti) in enumerate(samples) if ti == t]
        off, col, goal = game.check_states(np.array([samples[i][0] for i in idx]), t)
        for j, i in enumerate(idx):
            out[i] = (bool(off[j]), bool(col[j]), bool(goal[j]))
    return out


def compare_now(game, ev, samples) -> np.ndarray:
    """Asserts the current-state predicates; returns how often (offroad, collide, goal) held."""
    held = np.zeros(3, dtype=int)
    for (q, t), expected in zip(samples, _engine_now(game, samples)):
        _set(ev, q, t)
        got = (ev.call("offroad_now"), ev.call("collide_now"), ev.call("goal_now"))
        assert got == expected, f"state {q.tolist()} at t={t}: model {got}, engine {expected}"
        if t == 0:  # the queries' predicates at the initial time are the current state's
            assert (ev.call("offroad"), ev.call("collide"), ev.call("goal")) == expected
        held += expected
    return held


def compare_steps(game, ev, samples) -> np.ndarray:
    """Asserts guards, successors and period flags for every (action, move); returns the flag counts."""
    held = np.zeros(5, dtype=int)
    samples = [(q, min(t, game.horizon - 1)) for q, t in samples]
    for t in sorted({t for _, t in samples}):
        batch = np.array([q for q, ti in samples if ti == t])
        tr = game.successors(batch, t)
        for i, q in enumerate(batch):
            for a in range(game.n_actions):
                for m in range(game.n_moves):
                    _set(ev, q, t)
                    ev.call("set_move", m)
                    allowed = ev.call("can_act", a)
                    ev.call("step", a)
                    got = (allowed, ev.get("q"), ev.get("t"), ev.get("off"), ev.get("collided"), ev.get("reached"),
                           ev.get("reached_safe"))
                    exp = (bool(tr.allowed[i, a]), [int(v) for v in tr.nxt[i, a, m]], t + 1,
                           bool(tr.offroad[i, a, m]), bool(tr.collide[i, a, m]), bool(tr.goal[i, a, m]),
                           bool(tr.goal_safe[i, a, m]))
                    assert got == exp, f"state {q.tolist()} t={t} action {a} move {m}: model {got}, engine {exp}"
                    assert (ev.call("offroad"), ev.call("collide"), ev.call("goal"), ev.call("goal_safe")) == exp[3:]
                    held += (not exp[0], exp[3], exp[4], exp[5], exp[6])
    return held


def run_differential(game, n_spread: int, n_steps: int, seed: int = 0):
    xml_text, _ = export_uppaal(game, None)
    ev = evaluate.Evaluator.from_model(xml_text)
    rng = np.random.default_rng(seed)
    explored = explored_states(game, rng)
    spread = spread_states(game, n_spread, rng)
    now = compare_now(game, ev, spread + explored)
    picks = [explored[i] for i in rng.choice(len(explored), min(n_steps, len(explored)), replace=False)]
    # states at the goal, stepped from the period before: the period's goal flags
    at_goal = [(q, t - 1) for (q, t), flags in zip(spread, _engine_now(game, spread)) if t >= 1 and flags[2]]
    steps = compare_steps(game, ev, picks + at_goal[:n_steps])
    return now, steps


def _demo_game(demo_dir, name, **overrides):
    return GameModel(load_task(demo_dir[name]), DEMOS[name].options().with_(**overrides))


# ------------------------------------------------------------------------------------------------ tests
@pytest.mark.parametrize("name", ["overtake", "tjunction"])
def test_demo_default_preset(demo_dir, name):
    game = _demo_game(demo_dir, name)
    assert game.options.dynamics == "ks" and game.k > 1
    now, steps = run_differential(game, n_spread=240, n_steps=5, seed=1)
    # the samples exercise both outcomes of every predicate
    assert 0 < now[0] < 240 and now[1] > 0 and now[2] > 0, now
    assert steps[1] > 0 and steps[3] > 0 and steps[4] > 0, steps


def test_demo_thin_preset(demo_dir):
    task = load_task(demo_dir["overtake"])
    game = GameModel.from_task(task, "unicycle", horizon=4)
    now, steps = run_differential(game, n_spread=120, n_steps=4, seed=2)
    assert now[0] > 0 and now[1] > 0 and now[2] > 0, now
    assert steps[3] > 0, steps


def test_demo_nondeterministic_circles(demo_dir):
    game = _demo_game(demo_dir, "overtake", opponents="nondeterministic", collision="circles", horizon=4)
    assert game.opponents.count == 1 and game.n_moves == 3
    now, steps = run_differential(game, n_spread=120, n_steps=4, seed=3)
    assert now[1] > 0 and steps[1] > 0 and steps[3] > 0, (now, steps)


def test_demo_nondeterministic_exact_unicycle(demo_dir):
    game = _demo_game(demo_dir, "tjunction", opponents="nondeterministic", horizon=3, period_steps=4)
    game_u = GameModel(game.task, game.options.with_(dynamics="unicycle", inputs=((0.0, 0.0), (2.0, 0.3),
                                                                                   (-3.0, -0.3))))
    for g in (game, game_u):
        run_differential(g, n_spread=60, n_steps=3, seed=4)


@pytest.mark.parametrize("overrides", [dict(period_steps=3, opponents="nondeterministic"),
                                       dict(period_steps=2, collision="exact")], ids=["k3-nondet", "k2-exact"])
def test_paper_dynamics_outside_the_preset(demo_dir, overrides):
    game = GameModel.from_task(load_task(demo_dir["overtake"]), "paper", horizon=4, **overrides)
    now, steps = run_differential(game, n_spread=100, n_steps=3, seed=9)
    assert now[0] > 0 and now[1] > 0 and steps[0] > 0, (now, steps)


def test_default_preset_centre_distance_collision(demo_dir):
    game = _demo_game(demo_dir, "overtake", collision="centre-distance", opponents="nondeterministic", horizon=4)
    now, steps = run_differential(game, n_spread=60, n_steps=3, seed=9)
    assert now[1] > 0 and steps[1] + steps[2] > 0 and steps[3] > 0, (now, steps)


@pytest.mark.parametrize("file_name", PAPER_NAMES)
def test_paper_scenarios_default_preset(file_name):
    path = PAPER_DIR / file_name
    if not path.exists():
        pytest.skip(f"shared scenario {path} not found")
    game = GameModel.from_task(load_task(path), "default", horizon=3)
    now, steps = run_differential(game, n_spread=120, n_steps=3, seed=5)
    assert now[0] > 0 and now[2] > 0 and steps[3] > 0, (now, steps)


def test_goal_shapes(demo_dir):
    """goal_now against Goal.reached_many for goals the demos lack: circles, a shape group, a goal state
    without position, a wrap-around orientation interval and a velocity interval."""
    import dataclasses

    from commonupproad.scenario.shapes import Circle, Polygon, Rectangle, ShapeGroup
    from commonupproad.scenario.task import AngleInterval, Goal, GoalState, Interval

    task = load_task(demo_dir["overtake"])
    x0, y0 = task.ego.initial_state.position
    tri = Polygon(np.array([[x0 + 10.0, y0 - 2.0], [x0 + 20.0, y0 - 2.0], [x0 + 15.0, y0 + 3.0]]))
    goal = Goal((
        GoalState(Interval(0, 40), position=Circle(2.5, (x0 + 5.0, y0))),
        GoalState(Interval(10, 30), position=ShapeGroup((tri, Circle(1.0, (x0 + 30.0, y0 + 1.0)),
                                                         Rectangle(4.0, 2.0, (x0 + 40.0, y0), 0.3))),
                  orientation=AngleInterval(3.0, -3.0)),  # wraps through +-pi
        GoalState(Interval(20, 25), velocity=Interval(4.0, 9.0)),
    ))
    game = GameModel(dataclasses.replace(task, goal=goal), DEMOS["overtake"].options().with_(horizon=6))
    ev = evaluate.Evaluator.from_model(export_uppaal(game, None)[0])
    rng = np.random.default_rng(8)
    res = game.dynamics.resolution()
    samples = []
    for _ in range(400):
        q = game.initial_state().copy()
        q[0] = int(round(rng.uniform(x0 - 2.0, x0 + 45.0) / res[0]))
        q[1] = int(round(rng.uniform(y0 - 4.0, y0 + 4.0) / res[1]))
        q[4] = int(round(rng.uniform(-4.0, 4.0) / res[4]))
        q[3] = int(round(rng.uniform(0.0, 12.0) / res[3]))
        samples.append((q, int(rng.integers(0, game.horizon + 1))))
    held = 0
    for (q, t), (_, _, expected) in zip(samples, _engine_now(game, samples)):
        _set(ev, q, t)
        assert ev.call("goal_now") == expected, (q.tolist(), t)
        assert ev.call("dist_goal") == pytest.approx(float(game.distance_to_goal(q)), abs=1e-9)
        held += expected
    assert 40 < held < 360, held
