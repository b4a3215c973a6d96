"""Figures, the strategy fan and the Markdown report on the overtake demo."""
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from commonupproad.commonroad import plots
from commonupproad.commonroad.fan import fan_gif, fan_trajectories, render_fan_frames, sample_fan
from commonupproad.commonroad.report_md import write_report_md
from commonupproad.commonroad.trajectory import run_to_trajectory
from commonupproad.scenario import read_scenario
from commonupproad.scenario.demos import DEMOS
from commonupproad.scenario.shapes import Rectangle


@pytest.fixture(scope="module")
def setup(demo_synthesis):
    task, game, plan = demo_synthesis("overtake")
    assert plan.run is not None and plan.strategy is not None
    traj = run_to_trajectory(game, plan.run)
    scenario, problems = read_scenario(task.source)
    veh = (task.ego.vehicle.length, task.ego.vehicle.width)
    return task, game, plan, traj, scenario, problems, veh


def _check_png(path: Path, min_w=200, min_h=150):
    assert path.exists()
    with Image.open(path) as im:
        w, h = im.size
        arr = np.asarray(im.convert("RGB"), dtype=float)
    assert min_w <= w <= 4000 and min_h <= h <= 4000
    assert arr.var() > 0


def test_overview_png_with_fan(setup, tmp_path):
    task, game, plan, traj, scenario, problems, veh = setup
    ghosts = fan_trajectories(game, sample_fan(game, plan.graph, plan.strategy, 4, seed=1))
    _check_png(plots.overview_png(scenario, problems, traj, tmp_path / "overview.png", fan=ghosts, vehicle_size=veh))
    _check_png(plots.overview_png(scenario, problems, traj, tmp_path / "plain.png"))


def test_obstacle_paths_start_at_initial_position(setup):
    scenario = setup[4]
    paths = plots.obstacle_paths(scenario)
    assert set(paths) == {o.obstacle_id for o in scenario.dynamic_obstacles}
    for oid, p in paths.items():
        assert p.ndim == 2 and p.shape[1] == 2 and len(p) > 1
        np.testing.assert_allclose(p[0], scenario.obstacle_by_id(oid).initial_state.position)


def test_profile_png(setup, tmp_path):
    task, traj = setup[0], setup[3]
    _check_png(plots.profile_png(traj, tmp_path / "profile.png", task.dt))


@pytest.mark.parametrize("resolution", [None, 1.0])
def test_heatmap_png(setup, tmp_path, resolution):
    task, game, plan, traj, scenario, problems, veh = setup
    _check_png(plots.heatmap_png(game, plan.graph, plan.strategy, 2, tmp_path / "heat.png", resolution=resolution,
                                 scenario=scenario, problems=problems))


def test_heatmap_counts_equal_strategy(setup):
    game, plan = setup[1], setup[2]
    rng = np.random.default_rng(0)
    for t in (1, 3, 4):
        data = plots.heatmap_data(game, plan.graph, plan.strategy, t)
        allowed = plan.strategy.allowed[t]
        assert len(data["state_counts"]) == len(plan.graph.layers[t])
        for i in rng.choice(len(allowed), size=min(10, len(allowed)), replace=False):
            q = plan.graph.layers[t][i]
            assert data["state_counts"][i] == len(plan.strategy.allowed_actions(q, t))
            # the cell of the state holds the max over the states at the same position
            cell = data["inverse"][i]
            same = np.flatnonzero(data["inverse"] == cell)
            assert data["counts"][cell] == allowed[same].sum(axis=1).max()
            assert data["allowed_sets"][cell] & int(sum(1 << int(a) for a in np.flatnonzero(allowed[i]))) \
                == int(sum(1 << int(a) for a in np.flatnonzero(allowed[i])))
        binned = plots.heatmap_data(game, plan.graph, plan.strategy, t, resolution=2.0)
        assert binned["counts"].max() == data["counts"].max() and len(binned["xy"]) <= len(data["xy"])
    horizon = plots.heatmap_data(game, plan.graph, plan.strategy, len(plan.strategy.allowed))
    assert (horizon["counts"] == 0).all()


def test_fan_follows_strategy_and_is_safe(setup):
    task, game, plan, traj, scenario, problems, veh = setup
    runs = sample_fan(game, plan.graph, plan.strategy, 6, seed=3)
    assert len(runs) == 6
    road = task.road.drivable_area
    for run in runs:
        assert len(run.actions) == game.horizon and len(run.qstates) == game.horizon + 1
        np.testing.assert_array_equal(run.qstates[0], game.initial_state())
        for t, (a, m) in enumerate(zip(run.actions, run.moves)):
            assert a in plan.strategy.allowed_actions(run.qstates[t], t)
            i = plan.graph.index_of(t, run.qstates[t])
            assert plan.graph.index_of(t + 1, run.qstates[t + 1]) == plan.graph.succ[t][i, a, m] >= 0
        tr = run_to_trajectory(game, run)
        assert len(tr) == game.horizon * game.k + 1
        for x, y, th, _ in tr.states:
            assert road.covers(Rectangle(veh[0], veh[1], (float(x), float(y)), float(th)).shapely)


def test_fan_differs_and_is_deterministic(setup):
    game, plan = setup[1], setup[2]
    a = sample_fan(game, plan.graph, plan.strategy, 5, seed=0)
    b = sample_fan(game, plan.graph, plan.strategy, 5, seed=0)
    c = sample_fan(game, plan.graph, plan.strategy, 5, seed=1)
    assert [r.actions for r in a] == [r.actions for r in b]
    assert all(np.array_equal(x.qstates, y.qstates) for x, y in zip(a, b))
    assert len({r.actions for r in a}) >= 3  # the runs spread over the permissive strategy
    assert [r.actions for r in a] != [r.actions for r in c]


def test_fan_gif_and_mp4(setup, tmp_path):
    task, game, plan, traj, scenario, problems, veh = setup
    ghosts = fan_trajectories(game, sample_fan(game, plan.graph, plan.strategy, 3, seed=0))
    path = fan_gif(scenario, problems, ghosts, tmp_path / "fan.gif", every=4, vehicle_size=veh)
    with Image.open(path) as im:
        assert im.n_frames == len(range(0, len(ghosts[0]), 4)) and im.size[0] >= 200
    frames = render_fan_frames(scenario, problems, ghosts[:1], veh, every=8)
    assert np.stack(frames).var() > 0
    out = plots.write_mp4(frames, tmp_path / "fan.mp4", fps=5)
    if plots.mp4_encoder() is None:
        assert out is None
    else:  # the [test] extra installs imageio-ffmpeg: the MP4 must exist and decode to the same frames
        import imageio.v2 as iio2

        assert out is not None and out.stat().st_size > 0
        decoded = iio2.mimread(out, format="FFMPEG", memtest=False)
        assert len(decoded) == len(frames)
        assert decoded[0].shape[:2] == tuple(n + n % 2 for n in np.asarray(frames[0]).shape[:2])
    assert plots.write_mp4([], tmp_path / "empty.mp4", fps=5) is None


def test_report_md(demo_dir, tmp_path):
    from commonupproad.planning import run_plan

    # a short game: every section of the report (the checker's verdicts too) without the full demo's search
    report = run_plan(demo_dir["overtake"], tmp_path / "out", options=DEMOS["overtake"].options().with_(horizon=5),
                      gif=False, planner="single")
    # fan.gif is written only when asked for: this run did not ask (test_fan_gif_is_written_only_when_asked_for)
    assert "heatmap" in report.outputs and "fan" not in report.outputs
    assert not (tmp_path / "out" / "fan.gif").exists()
    images = {"overview": "overview.png", "speed and steering": "img/profile.png"}
    path = write_report_md(report.to_dict(), tmp_path / "out" / "report.md", images)
    text = path.read_text()
    assert report.verdict in text and report.scenario_id in text
    for check in report.validation["checks"]:
        assert f"| {check['name']} | {check['verdict']} |" in text
    for name, rel in images.items():
        assert f"![{name}]({rel})" in text
    for q in report.queries:
        assert q in text
    assert str(report.search["states"]) in text and "peak memory" in text
    for a in report.actions:
        assert a in text
    # also accepts the PlanReport itself, and an unplanned report without validation
    assert write_report_md(report, tmp_path / "r2.md").read_text() == write_report_md(
        report.to_dict(), tmp_path / "r3.md").read_text()
    bare = dict(report.to_dict(), safe=False, actions=(), validation={}, verdict="no_safe_plan")
    assert "(no plan)" in write_report_md(bare, tmp_path / "r4.md").read_text()
    assert "- why:" not in write_report_md(bare, tmp_path / "r4.md").read_text()
    why = "no safe plan from time step 0: every action sequence is defeated by time step 26"
    explained = dict(bare, explanation={"summary": why, "counterexample": {"time_step": 26}})
    assert f"- why: {why}" in write_report_md(explained, tmp_path / "r5.md").read_text()


def test_fan_gif_is_written_only_when_asked_for(demo_dir, tmp_path):
    from commonupproad.planning import run_plan

    # the run that does not ask (the same demo, horizon and outputs but for the fan) is test_report_md's
    options = DEMOS["overtake"].options().with_(horizon=5)
    asked = run_plan(demo_dir["overtake"], tmp_path / "asked", options=options, gif=False, validate=False,
                     planner="single", fan=True)
    with Image.open(asked.outputs["fan"]) as im:
        assert im.n_frames > 1


def test_the_road_is_drawn_from_the_lanelets(demo_dir):
    import shapely

    from commonupproad.commonroad.scene import goal_outlines, road_bounds, road_outlines

    for path in demo_dir.values():
        scenario, problems = read_scenario(path)
        network = scenario.lanelet_network
        outlines = road_outlines(network)
        assert len(outlines) == len(network.lanelets)
        for outline, lanelet in zip(outlines, network.lanelets):  # shapely judges: the lanelet's own polygon
            assert shapely.Polygon(outline).symmetric_difference(lanelet.polygon.shapely_object).area < 1e-6
        bounds = road_bounds(network)
        drawn = [b for style, lines in bounds.items() for b in lines]
        every = [np.asarray(getattr(l, f"{s}_vertices"))[:, :2] for l in network.lanelets for s in ("left", "right")]
        for b in every:  # every bound is drawn (or named as unmarked) exactly once, whichever way it runs
            same = [d for d in drawn if d.shape == b.shape and (np.allclose(d, b, atol=0.01)
                                                                 or np.allclose(d[::-1], b, atol=0.01))]
            assert len(same) == 1
        goals = goal_outlines(problems, network)
        assert goals and all(len(g) >= 3 for g in goals)
