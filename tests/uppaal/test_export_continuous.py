"""Differential test of the continuous-time UPPAAL export: the exported step() (swept ego area against
swept obstacles and the road, chord-deviation bound) against the engine's continuous successors."""
from __future__ import annotations

import pytest

evaluate = pytest.importorskip("commonupproad.uppaal.evaluate")

from commonupproad.game import GameModel  # noqa: E402
from commonupproad.game.options import preset  # noqa: E402
from commonupproad.scenario.demos import DEMOS  # noqa: E402
from commonupproad.scenario.loader import load_task  # noqa: E402
from commonupproad.uppaal.lang import check_model  # noqa: E402
from commonupproad.uppaal.export import export_uppaal  # noqa: E402

from test_export_differential import run_differential  # noqa: E402  (rootdir-relative, as tests/engine)


def _game(demo_dir, name, preset_name="default", **kw):
    return GameModel(load_task(demo_dir[name]), preset(preset_name, time="continuous", **kw))


@pytest.mark.parametrize("name", ["crossing", "overtake"])
def test_continuous_ks_export_agrees_with_the_engine(demo_dir, name):
    game = _game(demo_dir, name, period_steps=5, horizon=4)
    xml, _ = export_uppaal(game, None)
    assert check_model(xml).ok
    assert "check_swept" in xml and "time continuous" in xml
    now, steps = run_differential(game, n_spread=60, n_steps=6, seed=2)
    assert steps[1] + steps[2] > 0, steps  # some stepped transition is unsafe


def test_continuous_unicycle_export_agrees_with_the_engine(demo_dir):
    game = _game(demo_dir, "tjunction", "unicycle", period_steps=4, horizon=4)
    now, steps = run_differential(game, n_spread=30, n_steps=5, seed=3)


def test_crossing_cruise_is_unsafe_in_the_continuous_export_only(demo_dir):
    """The crossing demo's drive-on run: the exported continuous model flags the period of the clip."""
    task = load_task(demo_dir["crossing"])
    for time, expect in (("sampled", False), ("continuous", True)):
        game = GameModel(task, DEMOS["crossing"].options().with_(time=time))
        ev = evaluate.Evaluator.from_model(export_uppaal(game, None)[0])
        unsafe = False
        for _ in range(game.horizon):
            ev.call("step", 0)
            unsafe = unsafe or ev.get("collided") or ev.get("off")
        assert unsafe == expect, time
