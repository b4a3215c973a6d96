"""The plan's pictures drawn in a forked process are those drawn in the calling process, pixel for pixel."""
import copy
import os
import signal
from dataclasses import replace

import numpy as np
import pytest
from PIL import Image, ImageSequence

from commonupproad.commonroad.fan import fan_trajectories, sample_fan
from commonupproad.commonroad.files import ego_obstacle
from commonupproad.commonroad.pictures import PictureJob, PictureProcess, draw_pictures, heatmap_data
from commonupproad.commonroad.trajectory import run_to_trajectory
from commonupproad.scenario import read_scenario


@pytest.fixture(scope="module")
def job_and_scene(demo_synthesis):
    task, game, plan = demo_synthesis("overtake")
    traj = run_to_trajectory(game, plan.run)
    scenario, problems = read_scenario(task.source)
    ghosts = fan_trajectories(game, sample_fan(game, plan.graph, plan.strategy, 3, seed=2))
    job = PictureJob(traj=traj, vehicle_size=(task.ego.vehicle.length, task.ego.vehicle.width), dt=task.dt,
                     gif=True, gif_every=3, plots=True,
                     heatmap=dict(heatmap_data(game, plan.graph, plan.strategy, 2), strategy=plan.strategy.name),
                     heatmap_layer=2, fan=ghosts, fan_gif=False)
    return task, traj, scenario, problems, job


def _pixels(path) -> list:
    with Image.open(path) as im:
        return [np.asarray(frame.convert("RGB")).copy() for frame in ImageSequence.Iterator(im)]


def _same_pictures(a: dict, b: dict) -> None:
    assert set(a) == set(b) == {"gif", "heatmap", "overview", "profile"}
    for kind in a:
        fa, fb = _pixels(a[kind]), _pixels(b[kind])
        assert len(fa) == len(fb), kind
        for x, y in zip(fa, fb):
            assert x.shape == y.shape and np.array_equal(x, y), kind


def test_the_process_draws_what_the_caller_draws(job_and_scene, tmp_path):
    _, _, scenario, problems, job = job_and_scene
    here, seconds = draw_pictures(scenario, problems, job, tmp_path / "here")
    assert set(seconds) == {"gif", "plots"} and all(s > 0 for s in seconds.values())
    (tmp_path / "there").mkdir()
    there, seconds_there = PictureProcess(scenario, problems, tmp_path / "there").start(job).result()
    assert set(seconds_there) == {"gif", "plots"}
    assert all(os.path.dirname(p) == str(tmp_path / "there") for p in there.values())
    _same_pictures(here, there)


def test_the_ego_added_as_an_obstacle_and_excluded_draws_the_same(job_and_scene, tmp_path):
    """The forked process keeps the scenario as read; the caller's holds the planned ego by then."""
    task, traj, scenario, problems, job = job_and_scene
    with_ego = copy.deepcopy(scenario)
    ego = ego_obstacle(with_ego, task, traj, frozenset(problems.planning_problem_dict))
    with_ego.add_objects(ego)
    plain, _ = draw_pictures(scenario, problems, job, tmp_path / "plain")
    excluded, _ = draw_pictures(with_ego, problems, replace(job, ego_id=ego.obstacle_id), tmp_path / "excluded")
    _same_pictures(plain, excluded)


def test_an_error_while_drawing_is_raised_by_result(job_and_scene, tmp_path):
    _, _, scenario, problems, job = job_and_scene
    bad = replace(job, traj=None, plots=False)
    with pytest.raises(AttributeError):
        draw_pictures(scenario, problems, bad, tmp_path / "a")
    pending = PictureProcess(scenario, problems, tmp_path / "b").start(bad)
    with pytest.raises(AttributeError):
        pending.result()


def test_a_process_that_died_leaves_the_pictures_to_the_caller(job_and_scene, tmp_path):
    _, _, scenario, problems, job = job_and_scene
    small = replace(job, plots=False)
    process = PictureProcess(scenario, problems, tmp_path)
    os.kill(process._proc.pid, signal.SIGKILL)
    process._proc.join(5)
    outputs, seconds = process.start(small).result()
    assert set(outputs) == {"gif"} and (tmp_path / "plan.gif").stat().st_size > 1000 and "gif" in seconds


def test_close_ends_an_unused_process(job_and_scene, tmp_path):
    _, _, scenario, problems, _ = job_and_scene
    process = PictureProcess(scenario, problems, tmp_path)
    process.close()
    assert not process._proc.is_alive()
    assert list(tmp_path.iterdir()) == []
