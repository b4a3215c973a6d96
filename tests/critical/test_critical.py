"""Critical-scenario generation: every variant loads, is avoidable (valid_solution accepts the written
solution), keeps the stated bounds, and leaves the ego strictly less room than the original."""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import shapely

from commonupproad.critical import BehaviourBounds, CriticalOptions, Profile, room, run_critical
from commonupproad.critical.behaviour import Context, admissible, retime, track_of
from commonupproad.scenario import load_task
from commonupproad.scenario.loader import read_scenario

from critical_roads import following, write

NAIVE_PLANNER = '''
import numpy as np
from commonroad.scenario.state import KSState
from commonroad.scenario.trajectory import Trajectory


def constant_speed(scenario, planning_problem):
    """Keeps its lane and speed: no reaction to the vehicle ahead."""
    s0 = planning_problem.initial_state
    v, th = float(s0.velocity), float(s0.orientation)
    states = [KSState(time_step=t, position=np.array(s0.position) + v * t * scenario.dt * np.array([np.cos(th),
              np.sin(th)]), steering_angle=0.0, velocity=v, orientation=th) for t in range(0, 61)]
    return Trajectory(0, states)
'''


@pytest.fixture(scope="module")
def fast(tmp_path_factory):
    """One variant, no GIF, no planner under test: the default suite's end-to-end run."""
    base = tmp_path_factory.mktemp("critical-fast")
    src = write(base)
    return src, base / "out", run_critical(src, base / "out", options=CriticalOptions(count=1, opponents=1,
                                                                                       gif=False))


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    base = tmp_path_factory.mktemp("critical")
    src = write(base)
    mod = base / "naive_planner_mod.py"
    mod.write_text(NAIVE_PLANNER)
    sys.path.insert(0, str(base))
    try:
        report = run_critical(src, base / "out", options=CriticalOptions(count=1, opponents=1),
                              planner="naive_planner_mod:constant_speed")
    finally:
        sys.path.remove(str(base))
    return src, base / "out", report


def _states(obs):
    return [obs.initial_state] + list(obs.prediction.trajectory.state_list)


@pytest.mark.slow
def test_variants_written_and_exhaustive(generated):
    src, out, report = generated
    assert len(report["variants"]) == 1
    assert report["search"]["exhaustive"] and report["search"]["behaviours_in_model"] == 64
    on_disk = json.loads((out / "critical.json").read_text())
    assert [v["name"] for v in on_disk["variants"]] == ["variant-1"]
    md = (out / "critical.md").read_text()
    assert "variant-1" in md and "original" in md
    for v in report["variants"]:
        assert (out / f"{v['name']}.gif").stat().st_size > 1000


def test_variants_load_and_keep_the_planning_problem(fast):
    src, out, report = fast
    _, problems0 = read_scenario(src)
    pp0 = next(iter(problems0.planning_problem_dict.values()))
    for v in report["variants"]:
        from commonroad.common.file_reader import CommonRoadFileReader

        scenario, problems = CommonRoadFileReader(str(out / f"{v['name']}.xml")).open()
        pp = problems.planning_problem_dict[pp0.planning_problem_id]
        assert np.allclose(pp.initial_state.position, pp0.initial_state.position)
        assert pp.initial_state.velocity == pytest.approx(pp0.initial_state.velocity)
        assert len(scenario.dynamic_obstacles) == 1


def test_every_variant_is_avoidable_by_valid_solution(fast):
    from commonroad.common.solution import CommonRoadSolutionReader
    from commonroad_dc.feasibility.solution_checker import valid_solution

    src, out, report = fast
    for v in report["variants"]:
        scenario, problems = read_scenario(out / f"{v['name']}.xml")
        solution = CommonRoadSolutionReader.open(str(out / f"{v['name']}-solution.xml"))
        assert valid_solution(scenario, problems, solution)[0]


def test_opponent_trajectories_keep_the_stated_bounds(fast):
    src, out, report = fast
    b = BehaviourBounds()
    rec_sc, _ = read_scenario(src)
    rec = _states(rec_sc.dynamic_obstacles[0])
    v_rec = np.array([s.velocity for s in rec])
    task = load_task(src)
    road = task.road.drivable_area.buffer(b.road_tolerance)
    for v in report["variants"]:
        scenario, _ = read_scenario(out / f"{v['name']}.xml")
        states = _states(scenario.dynamic_obstacles[0])
        vel = np.array([s.velocity for s in states])
        assert vel.min() >= 0 and vel.max() <= max(b.v_factor * v_rec.max(), v_rec.max() + b.v_extra) + 1e-6
        acc = np.convolve(np.diff(vel) / scenario.dt, np.ones(5) / 5, mode="valid")
        assert acc.min() >= b.a_min - 1e-6 and acc.max() <= b.a_max + 1e-6
        pos = np.array([s.position for s in states])
        assert np.all(np.diff(pos[:, 0]) >= -1e-9)  # along its path, never backwards
        assert all(road.contains(shapely.Point(p)) for p in pos)
        feas = v["feasibility"]["3"]
        assert feas["models_applied"] == ["KS", "PM"] and feas["pass"]


def test_every_variant_is_strictly_more_critical(fast):
    src, out, report = fast
    r0 = room(load_task(src)).room
    assert r0 == report["original"]["room"]["room"] > 0
    for v in report["variants"]:
        r = room(load_task(out / f"{v['name']}.xml")).room  # recomputed from the written file
        assert 0 < r < r0
        assert r == v["room"]["room"]


@pytest.mark.slow
def test_falsification_reports_the_naive_planner(generated):
    src, out, report = generated
    fals = report["falsification"]
    assert fals["variants"] == 1
    # the lead vehicle brakes harder than recorded in the top variant: keeping the speed runs into it
    assert fals["planner_fails_where_a_valid_solution_exists"] == ["variant-1"]
    for v in report["variants"]:
        assert not v["planner_under_test"]["valid"] and (out / f"{v['name']}-solution.xml").exists()


def test_recorded_profile_reproduces_the_recording(tmp_path):
    sc, _ = following()
    tr = track_of(sc.dynamic_obstacles[0])
    same = retime(tr, Profile(tr.obstacle_id, (0.0, 0.0, 0.0)), 0, sc.dt, BehaviourBounds())
    assert np.allclose(same.xy, tr.xy) and np.allclose(same.v, tr.v)


def test_braking_then_recovering_keeps_the_speed_difference_bounded():
    sc, _ = following()
    b = BehaviourBounds()
    tr = track_of(sc.dynamic_obstacles[0])
    new = retime(tr, Profile(tr.obstacle_id, (-4.0, 0.0, 0.0)), 0, sc.dt, b)
    assert new.v[10] == pytest.approx(tr.v[10] - 4.0)
    # after the last segment (3 s) it recovers at b.recovery m/s^2
    k = 30 + int(math.ceil(4.0 / b.recovery / sc.dt)) + 1
    assert new.v[k] == pytest.approx(tr.v[k])
    assert np.all(np.diff(new.xy[:, 0]) >= 0)


def test_admissible_rejects_a_collision_and_speeding(tmp_path):
    # a second vehicle stands 30 m ahead of the lead: accelerating hard runs into it
    from commonroad.geometry.shape import Rectangle
    from commonroad.scenario.obstacle import ObstacleType, StaticObstacle
    from commonroad.scenario.state import InitialState

    sc, pps = following()
    sc.add_objects(StaticObstacle(sc.generate_object_id(), ObstacleType.PARKED_VEHICLE, Rectangle(4.5, 1.8),
                                  InitialState(time_step=0, position=np.array([70.0, 1.75]), orientation=0.0,
                                               velocity=0.0)))
    from commonupproad.scenario.loader import task_from_commonroad

    task = task_from_commonroad(sc, pps, tmp_path / "x.xml")
    b = BehaviourBounds()
    tr = track_of(sc.dynamic_obstacles[0])
    ctx = Context(task, {tr.obstacle_id: tr}, b)
    verdict = admissible({tr.obstacle_id: retime(tr, Profile(tr.obstacle_id, (2.0, 2.0, 2.0)), 0, sc.dt, b)}, ctx)
    assert not verdict.ok and ("hits" in verdict.reason or "speed" in verdict.reason)


def _critical_in_process(args: list[str]) -> subprocess.CompletedProcess:
    """``commonupproad critical ARGS`` through the console entry point in this process."""
    import contextlib
    import io

    from commonupproad.cli import main

    out, err, code = io.StringIO(), io.StringIO(), 0
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            main(["critical", *args])
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    return subprocess.CompletedProcess(["critical", *args], code, out.getvalue(), err.getvalue())


def test_cli_bad_input_is_one_line(tmp_path):
    src = write(tmp_path)
    for args in (["--count", "0"],):
        res = _critical_in_process([str(src), "--out", str(tmp_path / "o"), *args])
        assert res.returncode == 2, res.stderr
        assert res.stderr.strip().count("\n") == 0 and res.stderr.startswith("error:")
    from commonupproad.critical.planners import load_planner
    from commonupproad.errors import InputError

    for spec in ("nomodule", "no_such_module_x:plan", "commonupproad.critical.planners:missing"):
        with pytest.raises(InputError):
            load_planner(spec)
    with pytest.raises(InputError):
        run_critical(tmp_path / "missing.xml", tmp_path / "o2")
    assert not (tmp_path / "o2").exists()


#: shared scenarios on which `critical` writes three confirmed variants (see docs/critical.md for the figures)
SHARED_CRITICAL = ("dev/ZAM_Zip-1_6_T-1.xml", "dev/USA_US101-6_1_T-1.xml", "paper/DEU_Muc-3_1_T-1.xml",
                   "dev/DEU_Guetersloh-36_1_T-1.xml", "paper/DEU_A9-2_1_T-1.xml")


@pytest.mark.slow
@pytest.mark.parametrize("rel", SHARED_CRITICAL)
def test_shared_scenarios_give_three_checked_variants(rel, tmp_path):
    from commonroad.common.file_reader import CommonRoadFileReader
    from commonroad.common.solution import CommonRoadSolutionReader

    from commonupproad.critical.checker import valid
    from conftest import SHARED, SHARED_REASON

    src = SHARED / "scenarios" / rel
    if not src.exists():
        pytest.skip(SHARED_REASON)
    report = run_critical(src, tmp_path, options=CriticalOptions(count=3, budget=150, gif=False))
    assert len(report["variants"]) >= 3, report["notes"] + [u.get("why") for u in report["unconfirmed"]]
    r0 = report["original"]["room"]["room"]
    b = BehaviourBounds()
    rec_sc, _ = read_scenario(src)
    for v in report["variants"]:
        path = tmp_path / f"{v['name']}.xml"
        scenario, problems = CommonRoadFileReader(str(path)).open()
        pid = report["planning_problem_id"]
        solution = CommonRoadSolutionReader.open(str(tmp_path / f"{v['name']}-solution.xml"))
        ok, why = valid(path, pid, solution)
        assert ok, why
        assert 0 < room(load_task(path, pid)).room < r0
        for sid in v["profiles"]:
            tr = track_of(scenario.obstacle_by_id(int(sid)))
            rec = track_of(rec_sc.obstacle_by_id(int(sid)))
            assert tr.v.min() >= 0 and tr.v.max() <= max(b.v_factor * rec.v.max(), rec.v.max() + b.v_extra) + 1e-6
            if any(v["profiles"][sid]):  # a changed vehicle: checked by the drivability checker
                assert v["feasibility"][sid]["pass"]
            else:  # an unchanged one keeps its recording
                assert np.allclose(tr.xy, rec.xy, atol=1e-3) and np.allclose(tr.v, rec.v, atol=1e-3)


@pytest.mark.parametrize("kind", ["extended_pm", "pm"])
def test_point_mass_recordings_keep_their_state_type(kind):
    """ExtendedPMState stores a speed (velocity_y is derived); PMState stores velocity components."""
    from commonroad.prediction.prediction import TrajectoryPrediction
    from commonroad.scenario.state import ExtendedPMState, PMState
    from commonroad.scenario.trajectory import Trajectory

    from commonupproad.critical.behaviour import changed_scenario

    sc, _ = following()
    obs = sc.dynamic_obstacles[0]
    old = obs.prediction.trajectory.state_list
    if kind == "pm":
        new = [PMState(time_step=s.time_step, position=s.position, velocity=s.velocity, velocity_y=0.0) for s in old]
    else:
        new = [ExtendedPMState(time_step=s.time_step, position=s.position, velocity=s.velocity, orientation=0.0,
                               acceleration=0.0) for s in old]
    obs.prediction = TrajectoryPrediction(Trajectory(1, new), obs.obstacle_shape)
    tr = track_of(obs, sc.dt)
    assert np.allclose(tr.v, 10.0)
    slower = retime(tr, Profile(obs.obstacle_id, (-2.0, 0.0, 0.0)), 0, sc.dt, BehaviourBounds())
    out = changed_scenario(sc, {obs.obstacle_id: slower})
    st = out.obstacle_by_id(obs.obstacle_id).prediction.trajectory.state_list[9]
    assert type(st).__name__ == type(new[0]).__name__
    assert st.velocity == pytest.approx(slower.v[10]) and slower.v[10] == pytest.approx(8.0)


def test_variant_gif_draws_the_checked_solution(fast, tmp_path):
    from commonroad.common.solution import CommonRoadSolutionReader

    from commonupproad.critical.job import _gif

    src, out, report = fast
    v = report["variants"][0]
    scenario, problems = read_scenario(out / f"{v['name']}.xml")
    traj = CommonRoadSolutionReader.open(str(out / f"{v['name']}-solution.xml")).planning_problem_solutions[0].trajectory
    gif = _gif(scenario, problems, load_task(src), traj, tmp_path / "v.gif")
    import imageio.v3 as iio

    frames = iio.imread(gif, index=None)
    assert len(frames) == (len(traj.state_list) + 1) // 2 and frames.shape[-1] in (3, 4)


def test_crime_measures_beside_ours_when_installed(fast):
    """With the `critical` extra, commonroad-crime's TTC and time-to-react are computed for the original and
    every variant; without it the report says they are not available."""
    src, out, report = fast
    data = json.loads((out / "critical.json").read_text())
    entries = [data["original"]] + data["variants"]
    try:
        import commonroad_crime  # noqa: F401
    except ImportError:
        assert all(e["crime"] == {"available": False} for e in entries)
        return
    for e in entries:
        crime = e["crime"]
        assert crime["available"] and "error" not in crime, crime
        assert crime["ttc_min_s"] is None or crime["ttc_min_s"] >= 0
        assert isinstance(crime["ttr_start_s"], (int, float, str))
