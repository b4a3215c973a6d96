"""--time on the command line: plan's default, the crossing demo in both modes, bad combinations, convert."""
from __future__ import annotations

import json

from test_cli import assert_bad_input, run_cli


def test_plan_crossing_sampled_and_continuous(tmp_path):
    r = run_cli("plan", "--demo-name", "crossing", "--time", "sampled", "--no-gif", "--no-plots", "--no-validate",
                "--quiet", "--json", "--out", tmp_path / "s", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    rep = json.loads(r.stdout)
    assert rep["time"] == "sampled" and rep["verdict"] == "goal_reached"
    # the single horizon with the demo's drive-on action has no safe strategy in continuous time (the
    # receding planner may then brake): by default plan checks continuously
    r = run_cli("plan", "--demo-name", "crossing", "--planner", "single", "--no-gif", "--no-plots", "--no-validate",
                "--quiet", "--json", "--out", tmp_path / "c", cwd=tmp_path)
    rep = json.loads(r.stdout)
    assert r.returncode == 1 and rep["time"] == "continuous" and rep["verdict"] == "no_safe_plan"
    # it explains itself: the crossing car defeats the one action sequence between the crossing's two time steps
    from commonupproad.scenario import load_task
    from commonupproad.scenario.demos import CROSSING_STEP, DEMOS

    car = load_task(DEMOS["crossing"].write(tmp_path)).dynamic_obstacles[0].id
    cex = rep["explanation"]["counterexample"]
    assert cex["obstacle_ids"] == [car] and cex["time_step"] == CROSSING_STEP + 1 and cex["between_time_steps"]
    assert rep["explanation"]["other_periods_tried"] is False
    assert json.loads((tmp_path / "c" / "report.json").read_text())["explanation"]["counterexample"] == cex


def test_time_continuous_needs_a_supported_model(tmp_path):
    r = run_cli("plan", "--demo", "--preset", "paper", "--time", "continuous", "--no-gif", "--out", tmp_path / "o",
                cwd=tmp_path)
    assert_bad_input(r, "continuous")
    assert not (tmp_path / "o").exists()
    r = run_cli("convert", "--demo-name", "crossing", "--time", "continuous", "--out", tmp_path / "m.xml",
                cwd=tmp_path)
    assert_bad_input(r, "continuous")  # convert's default preset is the paper's


def test_convert_continuous(tmp_path):
    r = run_cli("convert", "--demo-name", "crossing", "--preset", "default", "--time", "continuous", "--horizon", "2",
                "--out", tmp_path / "m.xml", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    text = (tmp_path / "m.xml").read_text()
    assert "check_swept" in text and "time continuous" in text


def test_query_time(tmp_path):
    q = "control: A[] !collide() && !offroad()"
    got = {t: run_cli("query", "--demo-name", "crossing", "--time", t, q, cwd=tmp_path) for t in ("sampled", "continuous")}
    assert all(r.returncode == 0 for r in got.values())
    assert "-> satisfied" in got["sampled"].stdout and "not satisfied" in got["continuous"].stdout
