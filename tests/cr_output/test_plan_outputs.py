"""Everything `plan` writes into --out, on the demo: files, pictures, strategy tree, report.md, UPPAAL model."""
import json

import numpy as np
import pytest
from PIL import Image

from commonupproad.planning import run_plan
from commonupproad.scenario.demos import DEMOS
from commonupproad.strategy.permissive import PermissiveTree
from commonupproad.uppaal.lang import check_model


@pytest.fixture(scope="module")
def planned(demo_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("plan")
    report = run_plan(demo_dir["overtake"], out, options=DEMOS["overtake"].options(), gif=False)
    return report, out


def test_outputs_exist(planned):
    report, out = planned
    for name in ("scenario", "solution", "overview", "profile", "heatmap", "strategy_table", "report", "report_md"):
        assert name in report.outputs, name
    for name in ("overview.png", "profile.png", "heatmap.png"):
        with Image.open(out / name) as im:
            assert im.size[0] > 200 and np.asarray(im).std() > 0
    data = json.loads((out / "report.json").read_text())
    assert data["validation"]["checks"][0]["name"] == "collision"
    # the game that was solved (the demo's KS preset) is exported as a UPPAAL model our checker accepts
    assert "model" in report.outputs and "queries" in report.outputs
    assert check_model(out / "model.xml").ok
    assert not any("no UPPAAL model" in n for n in data["notes"])


def test_report_md(planned):
    report, out = planned
    md = (out / "report.md").read_text()
    assert report.verdict in md and "kinematic feasibility" in md and "overview.png" in md


def test_strategy_files_are_the_permissive_safe_strategy(planned, demo_dir, demo_synthesis, tmp_path):
    report, out = planned
    _, game, plan = demo_synthesis("overtake")
    table = np.load(out / "strategy_safe.npz")
    for t in range(game.horizon):
        assert np.array_equal(table[f"states_{t}"], plan.graph.layers[t])
        assert np.array_equal(table[f"allowed_{t}"], plan.strategy.allowed[t])
    # a smaller game also gets the tree
    small = run_plan(demo_dir["overtake"], tmp_path, options=DEMOS["overtake"].options().with_(horizon=4),
                     gif=False, validate=False, planner="single")  # one horizon (auto would chain stages)
    tree = PermissiveTree.load(tmp_path / "strategy_safe.json")
    assert "strategy" in small.outputs and tree.size > 1


def test_paper_preset_writes_a_checked_uppaal_model(demo_dir, tmp_path):
    from commonupproad.game.options import preset
    from commonupproad.query import parse_query_file

    report = run_plan(demo_dir["overtake"], tmp_path, options=preset("paper", horizon=8), gif=False, plots=False,
                      validate=False)
    assert "model" in report.outputs and "queries" in report.outputs
    assert check_model(tmp_path / "model.xml").ok
    assert len(parse_query_file((tmp_path / "model.q").read_text()).queries) == 6


def test_report_json_fields(planned):
    report, out = planned
    data = json.loads((out / "report.json").read_text())
    assert data["verdict"] == report.verdict and isinstance(data["times"], dict) and "total" in data["times"]
    v = data["validation"]
    for key in ("collision_free", "road_compliant", "feasible", "goal_reached"):
        assert isinstance(v[key], bool)
    assert v["collision_free"] and v["road_compliant"] and v["goal_reached"] and v["feasible"]  # KS demo: valid
    assert v["valid"]


def test_receding_plan_writes_the_start_game_as_a_uppaal_model(demo_dir, tmp_path):
    report = run_plan(demo_dir["overtake"], tmp_path, options=DEMOS["overtake"].options(), gif=False, plots=False,
                      validate=False, planner="receding")
    data = json.loads((tmp_path / "report.json").read_text())
    assert data["engine"] == "receding" and data["receding"]["stages"]
    assert "model" in report.outputs and check_model(tmp_path / "model.xml").ok
    assert any("game of one horizon" in n for n in data["notes"])


def test_long_plans_are_animated_every_kth_time_step():
    from commonupproad.planning import MAX_GIF_FRAMES, gif_stride

    assert [gif_stride(n) for n in (1, 49, MAX_GIF_FRAMES)] == [1, 1, 1]
    for n in (MAX_GIF_FRAMES + 1, 1795, 10_000):
        k = gif_stride(n)
        assert len(range(0, n, k)) <= MAX_GIF_FRAMES < len(range(0, n, k - 1))
