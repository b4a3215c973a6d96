"""The ``commonupproad`` command line.

Bad input must exit with code 2 and exactly one line on stderr naming the cause
(no traceback); the happy paths must write loadable CommonRoad files. Most
cases call the console entry point ``commonupproad.cli.main`` in this process
(same argument parsing, error mapping and exit codes, without paying the
interpreter start and imports per case); ``--version`` and Ctrl-C run the
real command in a subprocess (``python -m commonupproad.cli``).
"""
from __future__ import annotations

import json
import re
import subprocess
import sys
import time
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from commonroad.common.file_reader import CommonRoadFileReader

import commonupproad

PLAN_FLAGS = ("--no-gif", "--quiet")


def run_cli(*args, cwd: Path, timeout: float = 300, subprocess_run: bool = False) -> subprocess.CompletedProcess:
    """``commonupproad ARGS`` in ``cwd``: in this process through ``cli.main`` (its stdout, stderr and exit
    code captured), or as a real subprocess with ``subprocess_run``."""
    argv = [str(a) for a in args]
    if subprocess_run:
        return subprocess.run([sys.executable, "-m", "commonupproad.cli", *argv],
                              capture_output=True, text=True, cwd=cwd, timeout=timeout)
    import contextlib
    import io
    import os

    from commonupproad.cli import main

    out, err = io.StringIO(), io.StringIO()
    here = os.getcwd()
    code = 0
    try:
        os.chdir(cwd)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), warnings.catch_warnings():
            try:
                main(argv)
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    finally:
        os.chdir(here)
    return subprocess.CompletedProcess(["commonupproad", *argv], code, out.getvalue(), err.getvalue())


def assert_bad_input(result: subprocess.CompletedProcess, *causes: str) -> str:
    """Exit code 2, one non-empty stderr line without a traceback, naming one of ``causes``."""
    err = result.stderr.strip()
    assert result.returncode == 2, f"exit {result.returncode}; stderr: {result.stderr!r}"
    assert err, "stderr is empty"
    assert "\n" not in err, f"stderr has several lines: {result.stderr!r}"
    assert "Traceback" not in result.stderr
    assert any(c.lower() in err.lower() for c in causes), f"none of {causes} in {err!r}"
    return err


def read_commonroad(path: Path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return CommonRoadFileReader(str(path)).open()


# ------------------------------------------------------------------ bad input files
@pytest.fixture
def bad_files(tmp_path: Path, demo_dir) -> dict[str, Path]:
    """Broken inputs, each next to a fresh temporary directory."""
    files = {}
    files["missing"] = tmp_path / "missing.xml"
    files["not_xml"] = tmp_path / "not_xml.xml"
    files["not_xml"].write_text("hello {")
    files["not_commonroad"] = tmp_path / "foo.xml"
    files["not_commonroad"].write_text("<foo/>")

    # a CommonRoad file commonroad-io chokes on: every lanelet lost its left bound
    tree = ET.parse(demo_dir["overtake"])
    for ll in tree.getroot().iter("lanelet"):
        ll.remove(ll.find("leftBound"))
    files["no_left_bound"] = tmp_path / "no_left_bound.xml"
    tree.write(files["no_left_bound"])

    # <commonRoad> rooted, but garbage inside (no header attributes either)
    files["garbage"] = tmp_path / "garbage.xml"
    files["garbage"].write_text('<commonRoad><banana/><lanelet id="x"/></commonRoad>')

    # a valid CommonRoad file without planning problems
    tree = ET.parse(demo_dir["overtake"])
    root = tree.getroot()
    removed = root.findall("planningProblem")
    assert removed, "the demo file has no <planningProblem> to strip"
    for pp in removed:
        root.remove(pp)
    files["no_problem"] = tmp_path / "no_problem.xml"
    tree.write(files["no_problem"])
    return files


FILE_CASES = [
    ("missing", ["not found"]),
    ("not_xml", ["not an XML"]),
    ("not_commonroad", ["not a CommonRoad"]),
    ("no_left_bound", ["commonroad-io cannot read"]),
    ("garbage", ["commonroad-io cannot read"]),
]


@pytest.mark.parametrize("command", ["plan", "info"])
@pytest.mark.parametrize("case, causes", FILE_CASES, ids=[c for c, _ in FILE_CASES])
def test_bad_scenario_file(command, case, causes, bad_files, tmp_path):
    args = [command, bad_files[case]]
    if command == "plan":
        args += ["--out", tmp_path / "out", *PLAN_FLAGS]
    err = assert_bad_input(run_cli(*args, cwd=tmp_path), *causes)
    assert bad_files[case].name in err  # the message names the file


def test_plan_on_file_without_planning_problem(bad_files, tmp_path):
    assert_bad_input(
        run_cli("plan", bad_files["no_problem"], "--out", tmp_path / "out", *PLAN_FLAGS, cwd=tmp_path),
        "no planning problem",
    )


def test_plan_unknown_planning_problem(demo_dir, tmp_path):
    result = run_cli(
        "plan", demo_dir["overtake"], "--planning-problem", 999999, "--out", tmp_path / "out", *PLAN_FLAGS,
        cwd=tmp_path,
    )
    err = assert_bad_input(result, "no planning problem with id 999999")
    # it tells which ids exist
    _, problems = read_commonroad(demo_dir["overtake"])
    for pid in problems.planning_problem_dict:
        assert str(pid) in err.split("999999", 1)[1]


# ----------------------------------------------------------------- bad options
def test_out_under_a_regular_file(tmp_path):
    blocker = tmp_path / "file.txt"
    blocker.write_text("not a directory")
    assert_bad_input(
        run_cli("plan", "--demo", "--out", blocker / "sub", *PLAN_FLAGS, cwd=tmp_path),
        "cannot write", "not a directory",
    )
    assert blocker.read_text() == "not a directory"


def test_a_refused_out_is_refused_before_any_other_work(tmp_path, monkeypatch, capsys):
    """--out naming a file, or a folder holding another run's files, is one line and exit 2 before the checker's
    process starts or the scenario is read."""
    import commonupproad.cli as cli_module
    import commonupproad.planning as planning

    def never(*args, **kwargs):
        raise AssertionError("work started before --out was checked")

    monkeypatch.setattr(cli_module, "_start_checker", never)
    monkeypatch.setattr(planning, "load_inputs", never)
    blocker = tmp_path / "file.txt"
    blocker.write_text("keep me")
    previous = tmp_path / "previous"
    previous.mkdir()
    (previous / "report.json").write_text("{}")
    for out, words in ((blocker, "not a directory"), (previous, "holds the files of another run")):
        with pytest.raises(SystemExit) as exit_:
            cli_module.main(["plan", str(tmp_path / "missing.xml"), "--out", str(out)])
        err = capsys.readouterr().err.strip()
        assert exit_.value.code == 2 and words in err and len(err.splitlines()) == 1, err
    assert blocker.read_text() == "keep me" and (previous / "report.json").read_text() == "{}"


def test_out_is_a_regular_file(tmp_path):
    blocker = tmp_path / "file.txt"
    blocker.write_text("keep me")
    assert_bad_input(
        run_cli("plan", "--demo", "--out", blocker, *PLAN_FLAGS, cwd=tmp_path), "not a directory", "cannot write"
    )
    assert blocker.read_text() == "keep me"


OPTION_CASES = [
    ("neither_scenario_nor_demo", ["plan", *PLAN_FLAGS], ["SCENARIO", "--demo"]),
    ("both_scenario_and_demo", ["plan", "{demo}", "--demo", *PLAN_FLAGS], ["not both"]),
    ("demo_name_and_scenario", ["plan", "{demo}", "--demo-name", "tjunction", *PLAN_FLAGS], ["not both"]),
    ("horizon_zero", ["plan", "--demo", "--horizon", "0", *PLAN_FLAGS], ["horizon"]),
    ("period_zero", ["plan", "--demo", "--period-steps", "0", *PLAN_FLAGS], ["period"]),
    ("negative_margin", ["plan", "--demo", "--margin", "-1", *PLAN_FLAGS], ["margin"]),
    ("state_budget_zero", ["plan", "--demo", "--state-budget", "0", *PLAN_FLAGS], ["state-budget"]),
    ("time_limit_zero", ["plan", "--demo", "--time-limit", "0", *PLAN_FLAGS], ["time-limit"]),
    ("unknown_demo", ["plan", "--demo-name", "nowhere", *PLAN_FLAGS], ["unknown demo"]),
    ("mp4_without_gif", ["plan", "--demo", "--mp4", "--no-gif", *PLAN_FLAGS], ["--mp4", "--no-gif"]),
    ("fan_without_plots", ["plan", "--demo", "--fan", "--no-plots", *PLAN_FLAGS], ["--fan", "--no-plots"]),
    ("horizon_not_int", ["plan", "--demo", "--horizon", "ten", *PLAN_FLAGS], ["not a valid integer"]),
    ("unknown_plan_option", ["plan", "--demo", "--bogus", *PLAN_FLAGS], ["no such option"]),
    ("unknown_group_option", ["--bogus", "info", "x.xml"], ["no such option"]),
    ("unknown_command", ["frobnicate"], ["no such command"]),
    ("info_without_scenario", ["info"], ["missing argument"]),
]


@pytest.mark.parametrize("args, causes", [(a, c) for _, a, c in OPTION_CASES], ids=[i for i, _, _ in OPTION_CASES])
def test_bad_options(args, causes, demo_dir, tmp_path):
    args = [str(demo_dir["overtake"]) if a == "{demo}" else a for a in args]
    if args and args[0] == "plan":
        args += ["--out", str(tmp_path / "out")]
    assert_bad_input(run_cli(*args, cwd=tmp_path), *causes)
    # nothing was planned
    assert not (tmp_path / "out" / "report.json").exists()


# --------------------------------------------------------------------- happy paths
def test_version(tmp_path):
    result = run_cli("--version", cwd=tmp_path, subprocess_run=True)
    assert result.returncode == 0, result.stderr
    assert commonupproad.__version__ in result.stdout
    assert "commonupproad" in result.stdout


@pytest.mark.parametrize(
    "args, expected",
    [
        (["--help"], ["Usage", "info", "plan"]),
        (["-h"], ["Usage", "info", "plan"]),
        (["info", "--help"], ["Usage", "SCENARIO", "--json"]),
        (["plan", "--help"], ["Usage", "--demo", "--out", "--horizon", "--planning-problem", "--no-gif"]),
    ],
    ids=["group", "group-short", "info", "plan"],
)
def test_help(args, expected, tmp_path):
    result = run_cli(*args, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    for word in expected:
        assert word in result.stdout
    assert result.stderr == ""


def test_info_text(demo_dir, tmp_path):
    scenario, problems = read_commonroad(demo_dir["overtake"])
    result = run_cli("info", demo_dir["overtake"], cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    out = result.stdout
    assert re.search(rf"^lanelets\s+{len(scenario.lanelet_network.lanelets)}$", out, re.M), out
    assert re.search(
        rf"^obstacles\s+{len(scenario.static_obstacles)} static, {len(scenario.dynamic_obstacles)} dynamic$", out, re.M
    ), out
    assert str(scenario.scenario_id) in out
    assert re.search(rf"^planning problems {len(problems.planning_problem_dict)}$", out, re.M), out
    for pid in problems.planning_problem_dict:
        assert f"#{pid}:" in out


def test_info_json(demo_dir, tmp_path):
    for name, path in demo_dir.items():
        scenario, problems = read_commonroad(path)
        result = run_cli("info", path, "--json", cwd=tmp_path)
        assert result.returncode == 0, result.stderr
        data = json.loads(result.stdout)
        assert data["scenario_id"] == str(scenario.scenario_id), name
        assert data["lanelets"] == len(scenario.lanelet_network.lanelets), name
        assert data["static_obstacles"] == len(scenario.static_obstacles), name
        assert data["dynamic_obstacles"] == len(scenario.dynamic_obstacles), name
        assert data["dt"] == pytest.approx(scenario.dt), name
        assert [p["id"] for p in data["planning_problems"]] == list(problems.planning_problem_dict), name
        for p in data["planning_problems"]:
            pp = problems.planning_problem_dict[p["id"]]
            assert p["position"] == pytest.approx(list(pp.initial_state.position)), name
            assert len(p["goals"]) == len(pp.goal.state_list), name


# ------------------------------------------------------------------- plan --demo
@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    """One ``plan --demo --json --quiet`` run (with the GIF), shared by the output checks."""
    out = tmp_path_factory.mktemp("plan") / "out"
    result = run_cli("plan", "--demo", "--out", out, "--json", "--quiet", cwd=out.parent)
    return result, out


def test_plan_demo_succeeds(planned):
    result, out = planned
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["verdict"] == "goal_reached"
    assert report["safe"] is True and report["goal_reached"] is True
    assert isinstance(report["goal_time_step"], int)
    for name in ("scenario_with_plan.xml", "solution.xml", "plan.gif", "report.json"):
        assert (out / name).is_file(), name
    assert not (out / "plan.mp4").exists() and "mp4" not in report["outputs"]  # video only with --mp4
    assert json.loads((out / "report.json").read_text()) == report


def test_plan_demo_scenario_with_plan(planned, demo_dir):
    result, out = planned
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    demo_scenario, demo_problems = read_commonroad(demo_dir["overtake"])
    scenario, problems = read_commonroad(out / "scenario_with_plan.xml")
    assert scenario.dt == demo_scenario.dt
    assert len(scenario.lanelet_network.lanelets) == len(demo_scenario.lanelet_network.lanelets)
    assert len(scenario.static_obstacles) == len(demo_scenario.static_obstacles)
    assert len(scenario.dynamic_obstacles) == len(demo_scenario.dynamic_obstacles) + 1
    assert list(problems.planning_problem_dict) == list(demo_problems.planning_problem_dict)

    old_ids = {o.obstacle_id for o in demo_scenario.dynamic_obstacles}
    (ego,) = [o for o in scenario.dynamic_obstacles if o.obstacle_id not in old_ids]
    pp = problems.planning_problem_dict[report["planning_problem_id"]]
    assert ego.initial_state.time_step == pp.initial_state.time_step
    assert list(ego.initial_state.position) == pytest.approx(list(pp.initial_state.position), abs=0.01)
    steps = [s.time_step for s in ego.prediction.trajectory.state_list]
    assert len(steps) > 10
    assert steps[0] == ego.initial_state.time_step + 1
    assert steps == list(range(steps[0], steps[0] + len(steps))), "trajectory not at dt resolution"
    assert steps[-1] >= report["goal_time_step"]
    # the final state reaches the goal in commonroad-io's own judgement
    at_goal = [s for s in ego.prediction.trajectory.state_list if s.time_step == report["goal_time_step"]]
    assert at_goal and pp.goal.is_reached(at_goal[0])


def test_plan_demo_scenario_with_plan_is_schema_valid(planned):
    from commonroad.common.file_writer import CommonRoadFileWriter

    result, out = planned
    assert result.returncode == 0, result.stderr
    scenario, problems = read_commonroad(out / "scenario_with_plan.xml")
    obstacle_ids = {o.obstacle_id for o in scenario.obstacles}
    assert not obstacle_ids & set(problems.planning_problem_dict), "an obstacle shares a planning problem's id"
    assert CommonRoadFileWriter.check_validity_of_commonroad_file((out / "scenario_with_plan.xml").read_bytes())


def test_plan_demo_solution(planned):
    from commonroad.common.solution import CommonRoadSolutionReader

    result, out = planned
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    solution = CommonRoadSolutionReader.open(str(out / "solution.xml"))
    assert solution.planning_problem_ids == [report["planning_problem_id"]]
    (pps,) = solution.planning_problem_solutions
    assert pps.vehicle_type.name == "BMW_320i"
    steps = [s.time_step for s in pps.trajectory.state_list]
    assert steps == list(range(steps[0], steps[0] + len(steps)))
    assert steps[-1] >= report["goal_time_step"]


def test_plan_demo_gif(planned):
    from PIL import Image

    result, out = planned
    assert result.returncode == 0, result.stderr
    with Image.open(out / "plan.gif") as gif:
        assert gif.format == "GIF"
        assert gif.n_frames > 10


@pytest.mark.slow
def test_plan_tjunction_without_gif(tmp_path):
    out = tmp_path / "out"
    t0 = time.perf_counter()
    result = run_cli("plan", "--demo-name", "tjunction", "--no-gif", "--quiet", "--out", out, cwd=tmp_path)
    elapsed = time.perf_counter() - t0
    assert result.returncode == 0, result.stderr
    assert "goal_reached" in result.stdout
    assert "CURTjunction" in result.stdout
    assert (out / "scenario_with_plan.xml").is_file() and (out / "solution.xml").is_file()
    assert not (out / "plan.gif").exists()
    report = json.loads((out / "report.json").read_text())
    assert report["verdict"] == "goal_reached" and "gif" not in report["outputs"]
    print(f"tjunction plan took {elapsed:.1f} s")


@pytest.mark.slow
@pytest.mark.parametrize("planner", ["single", "receding"])
def test_ctrl_c_gives_clean_inconclusive_with_statistics(tmp_path, planner):
    """SIGINT during a long search: exit 3, a report with statistics, no traceback."""
    import signal
    import time

    proc = subprocess.Popen(
        [sys.executable, "-m", "commonupproad.cli", "plan", "--demo-name", "tjunction", "--planner", planner]
        + (["--preset", "unicycle", "--accelerations=-3,0,2", "--yaw-rates=-1,0,1", "--period-steps", "4",
            "--horizon", "15"] if planner == "single" else ["--steering-rates=-0.4,-0.2,0,0.2,0.4",
                                                           "--accelerations=-3,-1.5,0,1.5,3", "--stage-horizon", "7"])
        + ["--no-gif", "--quiet", "--state-budget", "100000000", "--time-limit", "600", "--out", str(tmp_path / "out")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    time.sleep(8)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 3, (out, err)
    assert "Traceback" not in err
    assert "inconclusive" in out + err
    if out:  # interrupted during the search: the report carries statistics
        assert "stopped by interrupt" in out
        assert ("receding" if planner == "receding" else "transitions") in out


def test_query_command_runs_the_papers_queries(tmp_path):
    qfile = tmp_path / "q.q"
    qfile.write_text("E[] !collide() && !offroad()\nstrategy safe = control: A[] !collide() && !offroad()\n"
                     "strategy r = maxE(reward)[<=MAXT]: <> goal() under safe\nA<> goal() under r\n")
    proc = run_cli("query", "--demo-name", "overtake", "--file", qfile, "--json", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    results = [json.loads(line) for line in proc.stdout.splitlines()]  # one JSON object per query
    assert [r["verdict"] for r in results] == ["satisfied", "satisfied", "satisfied", "satisfied"]
    assert results[1]["strategy"] == "safe" and results[0]["states"] > 0


@pytest.mark.parametrize("args,word", [
    (["-q", "A[] !collide( && x"], "1:15"),
    (["-q", "A[] banana > 1"], "unknown name"),
    (["-q", "A[] !collide() && !offroad() under nope"], "unknown strategy"),
    ([], "at least one"),
    (["--file", "/nonexistent/q.q"], "cannot read"),
])
def test_query_command_bad_input(args, word):
    proc = run_cli("query", "--demo-name", "overtake", *args, cwd=Path.cwd())
    assert proc.returncode == 2
    err = proc.stderr.strip()
    assert err and "\n" not in err and "Traceback" not in err and word in err
