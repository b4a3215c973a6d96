"""`commonupproad batch`: the same rows on every executor, a killed worker's task retried, --resume runs only
what is missing, limits fail a task with its reason.  Small tasks on the demo scenarios (unicycle preset,
horizons 2-3); the workers are real processes."""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from commonupproad.batch import BatchOptions, ProcessPool, Settings, make_tasks, run_batch, settings_grid
from commonupproad.batch.results import TIMING_COLUMNS, csv_rows, read_csv
from commonupproad.batch.tasks import planning_problem_ids
from commonupproad.batch.worker import plan_in_process, run_task

UNICYCLE = Settings(preset="unicycle")


@pytest.fixture(scope="module")
def scenarios(tmp_path_factory) -> Path:
    from commonupproad.scenario.demos import DEMOS

    d = tmp_path_factory.mktemp("scenarios")
    for name in ("overtake", "tjunction"):
        DEMOS[name].write(d)
    return d


def _rows(out: Path) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in read_csv(out / "results.csv")]


def test_tasks_are_every_planning_problem_under_every_grid_point(scenarios, tmp_path):
    grid = settings_grid(UNICYCLE, {"horizon": [2, 3], "margin": [0.0, 0.5]})
    tasks, notes = make_tasks([scenarios], grid)
    assert len(tasks) == 2 * 4 and not notes
    assert len({t.task_id for t in tasks}) == len(tasks)
    again, _ = make_tasks([scenarios], grid)
    assert [t.task_id for t in again] == [t.task_id for t in tasks]  # stable ids: --resume relies on them
    bad = tmp_path / "broken.xml"
    bad.write_text("<commonRoad><oops")
    tasks, notes = make_tasks([scenarios, bad], grid[:1], first=True)
    assert len(tasks) == 3 and tasks[-1].planning_problem is None and "not readable" in notes[0]
    assert planning_problem_ids(next(scenarios.glob("*Overtake*.xml"))) == [5]


def _solution(directory: Path):
    """A plan's solution.xml without its date (the trajectory, byte for byte), or None."""
    path = directory / "solution.xml"
    return re.sub(r' date="[^"]*"', "", path.read_text()) if path.exists() else None


class _PlannedInProcess(dict):
    """task id -> (row, solution) of the task planned in this process, without a worker (a warm ``plan``);
    each task is planned when its row is first looked up (the default suite asks for horizon 2 only)."""

    def __init__(self, tasks, out: Path):
        super().__init__()
        self._tasks, self._out = {t.task_id: t for t in tasks}, out

    def __missing__(self, task_id: str):
        (row,) = csv_rows([plan_in_process(self._tasks[task_id], self._out / task_id)])
        self[task_id] = ({k: v for k, v in row.items() if k not in TIMING_COLUMNS}, _solution(self._out / task_id))
        return self[task_id]


@pytest.fixture(scope="module")
def in_process(scenarios, tmp_path_factory) -> dict:
    """The reference: the tasks of horizons 2 and 3 planned in this process, without a worker (a warm ``plan``):
    task id -> (row, solution)."""
    tasks, _ = make_tasks([scenarios], settings_grid(UNICYCLE, {"horizon": [2, 3]}))
    return _PlannedInProcess(tasks, tmp_path_factory.mktemp("in-process"))


def _assert_as_in_process(out: Path, in_process: dict, ignore=()) -> None:
    """Every row and solution of the batch in ``out`` is the in-process one, bit for bit (timing aside)."""
    rows = _rows(out)
    assert rows
    for r in rows:
        ref, solution = in_process[r["task_id"]]
        assert r["limited_by"] == "", r  # small tasks far from every limit: nothing depends on the machine
        assert {k: v for k, v in r.items() if k not in ignore} == {k: v for k, v in ref.items() if k not in ignore}
        assert _solution(out / "plans" / r["task_id"]) == solution


def test_process_pool_gives_the_in_process_rows(scenarios, in_process, tmp_path, capsys):
    tasks, _ = make_tasks([scenarios], settings_grid(UNICYCLE, {"horizon": [2]}))
    pool = run_batch(tasks, tmp_path / "pool", ProcessPool(1), BatchOptions(progress=True))
    assert pool.exit_code == 0
    rows = _rows(tmp_path / "pool")
    assert len(rows) == len(tasks) and all(r["status"] == "ok" for r in rows)
    assert all(r["check_collision"] in ("pass", "fail") for r in rows)  # validated by the checker
    _assert_as_in_process(tmp_path / "pool", in_process)
    bar = capsys.readouterr().err
    assert "2/2" in bar and "done 2, failed 0" in bar and "/min" in bar  # the progress bar
    workers = {r["worker"] for r in read_csv(tmp_path / "pool" / "results.csv")}
    assert (tmp_path / "pool" / "summary.md").read_text().count("| ") > 4 and len(workers) >= 1
    assert (tmp_path / "pool" / "summary.png").stat().st_size > 1000
    assert (tmp_path / "pool" / "results.parquet").exists() == _has_pyarrow()


@pytest.mark.slow
def test_local_cluster_gives_the_rows_of_the_process_pool(scenarios, in_process, tmp_path):
    pytest.importorskip("distributed")
    from commonupproad.batch import DaskExecutor

    tasks, _ = make_tasks([scenarios], settings_grid(UNICYCLE, {"horizon": [2]}))
    pool = run_batch(tasks, tmp_path / "pool", ProcessPool(1), BatchOptions())
    dask = run_batch(tasks, tmp_path / "dask", DaskExecutor(local=True, jobs=1), BatchOptions())
    assert pool.exit_code == dask.exit_code == 0
    assert _rows(tmp_path / "pool") == _rows(tmp_path / "dask")
    _assert_as_in_process(tmp_path / "dask", in_process)


def test_a_time_limit_that_decides_a_task_is_named_in_its_row(scenarios, tmp_path):
    tasks, _ = make_tasks([next(scenarios.glob("*Overtake*.xml"))],
                          [Settings(preset="unicycle", horizon=3, validate=False, time_limit=1e-3)])
    record = plan_in_process(tasks[0], tmp_path / "limited")
    assert record["verdict"] == "inconclusive" and record["limited_by"] == "time limit"
    assert csv_rows([record])[0]["limited_by"] == "time limit"
    from commonupproad.batch.summary import write_png, write_summary

    text = write_summary([record], tmp_path, 1, 1.0, "in-process", 1).read_text()
    assert "## Decided by a limit of the machine" in text and "| time limit | 1 |" in text
    assert write_png([record], tmp_path).stat().st_size > 1000


@pytest.mark.slow
def test_shared_scenarios_plan_the_same_on_every_executor(shared_dir, tmp_path):
    """Two shared scenarios whose first plan misses the goal and a retry reaches it, with a limit far away:
    in-process, 2 workers of the process pool and a 2-worker LocalCluster give the same rows and the same
    trajectories, bit for bit (one worker: the tests on the demos)."""
    pytest.importorskip("distributed")
    from commonupproad.batch import DaskExecutor

    files = [shared_dir / "scenarios" / "dev" / "ZAM_Tjunction-1_42_T-1.xml",
             shared_dir / "scenarios" / "paper" / "DEU_Muc-11_1_T-1.xml"]
    files = [f for f in files if f.exists()] or pytest.skip("the shared T-junction and Munich scenarios are absent")
    tasks, _ = make_tasks(files, [Settings(time_limit=900.0)], first=True)
    records = [plan_in_process(t, tmp_path / "in-process" / t.task_id) for t in tasks]
    reference = {r["task_id"]: ({k: v for k, v in r.items() if k not in TIMING_COLUMNS},
                                _solution(tmp_path / "in-process" / r["task_id"])) for r in csv_rows(records)}
    for name, ex in [("pool2", ProcessPool(2)), ("dask2", DaskExecutor(local=True, jobs=2))]:  # 1: the demos
        outcome = run_batch(tasks, tmp_path / name, ex, BatchOptions(task_timeout=1800))
        assert outcome.exit_code == 0, name
        _assert_as_in_process(tmp_path / name, reference)


def _has_pyarrow() -> bool:
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        return False
    return True


def _kill_first_worker(running: Path, stop: threading.Event, killed: dict) -> None:
    while not stop.is_set():
        for marker in running.glob("*.json"):
            try:
                info = json.loads(marker.read_text())
            except (OSError, ValueError):
                continue
            os.kill(info["worker_pid"], signal.SIGKILL)
            killed.update(info, task=marker.stem)
            return
        time.sleep(0.01)


def _run_killing_one_worker(tasks, out: Path, executor) -> tuple:
    (out / "running").mkdir(parents=True)
    stop, killed = threading.Event(), {}
    killer = threading.Thread(target=_kill_first_worker, args=(out / "running", stop, killed), daemon=True)
    killer.start()
    try:
        outcome = run_batch(tasks, out, executor, BatchOptions())
    finally:
        stop.set()
        killer.join(5)
    assert killed, "no task was seen running"
    return outcome, killed


def _assert_only_the_killed_task_retried(tasks, outcome, killed) -> None:
    records = {r["task_id"]: r for r in outcome.records}
    assert set(records) == {t.task_id for t in tasks}  # every result is present
    hit = records[killed["task"]]
    assert hit["attempts"] == 2
    assert hit["status"] == "ok" or "worker died" in hit["error"]
    assert outcome.retried == 1
    for tid, r in records.items():
        if tid != killed["task"]:
            assert r["status"] == "ok" and r["attempts"] == 1, r  # bystanders of a broken pool count no attempt
    with pytest.raises(ProcessLookupError):
        os.kill(killed["child_pid"], 0)  # the task's process died with its worker


def test_a_killed_worker_is_replaced_and_its_task_retried(scenarios, in_process, tmp_path):
    # two tasks: the killed one and a bystander (four, of horizons 3 and 2, on two workers: the slow test below)
    tasks, _ = make_tasks([scenarios], settings_grid(UNICYCLE, {"horizon": [2]}))
    outcome, killed = _run_killing_one_worker(tasks, tmp_path / "out", ProcessPool(1))
    _assert_only_the_killed_task_retried(tasks, outcome, killed)
    if all(r["status"] == "ok" for r in outcome.records):  # a retry on a fresh worker: the rows of a warm plan
        _assert_as_in_process(tmp_path / "out", in_process, ignore=("attempts",))


@pytest.mark.slow
def test_a_killed_worker_of_two_costs_the_other_task_no_attempt(scenarios, in_process, tmp_path):
    """The broken pool terminates the healthy worker too: its task is resubmitted without an attempt."""
    tasks, _ = make_tasks([scenarios], settings_grid(UNICYCLE, {"horizon": [3, 2]}))
    outcome, killed = _run_killing_one_worker(tasks, tmp_path / "out", ProcessPool(2))
    _assert_only_the_killed_task_retried(tasks, outcome, killed)
    if all(r["status"] == "ok" for r in outcome.records):  # two workers and a retry: the rows of a warm plan
        _assert_as_in_process(tmp_path / "out", in_process, ignore=("attempts",))


@pytest.mark.slow
def test_a_killed_dask_worker_is_replaced_and_its_task_retried(scenarios, tmp_path):
    pytest.importorskip("distributed")
    from commonupproad.batch import DaskExecutor

    tasks, _ = make_tasks([scenarios], settings_grid(UNICYCLE, {"horizon": [3, 2]}))
    outcome, killed = _run_killing_one_worker(tasks, tmp_path / "out", DaskExecutor(local=True, jobs=2))
    _assert_only_the_killed_task_retried(tasks, outcome, killed)


@pytest.mark.slow
def test_batch_on_a_dask_scheduler_address(scenarios, tmp_path):
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=1, host="127.0.0.1", dashboard_address=None)
    try:
        r = subprocess.run([sys.executable, "-m", "commonupproad.cli", "batch", str(scenarios), "--out",
                            str(tmp_path / "o"), "--preset", "unicycle", "--horizon", "2", "--no-validate",
                            "--scheduler", cluster.scheduler_address], capture_output=True, text=True, timeout=600)
    finally:
        cluster.close()
    assert r.returncode == 0, r.stderr
    assert "Dask scheduler tcp://127.0.0.1" in r.stdout
    rows = read_csv(tmp_path / "o" / "results.csv")
    assert len(rows) == 2 and all(row["status"] == "ok" for row in rows)


def _batch_in_process(args: list[str]) -> subprocess.CompletedProcess:
    """``commonupproad ARGS`` through the console entry point in this process."""
    import contextlib
    import io

    from commonupproad.cli import main

    out, err, code = io.StringIO(), io.StringIO(), 0
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            main(list(args))
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    return subprocess.CompletedProcess(args, code, out.getvalue(), err.getvalue())


def test_interrupted_batch_resumes_with_only_the_missing_tasks(scenarios, tmp_path):
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "commonupproad.cli", "batch", str(scenarios), "--out", str(out), "--preset", "unicycle",
           "--horizon", "2,3", "--jobs", "1", "--no-validate", "--quiet"]
    env = dict(os.environ)
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    results = out / "results"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None and len(list(results.glob("*.json"))) < 1:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    first = {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in results.glob("*.json")}
    assert proc.returncode == 3, (stdout, stderr)
    assert "interrupted" in stdout and "--resume" in stdout and "Traceback" not in stderr
    assert 1 <= len(first) < 4
    assert not list((out / "plans").glob(".*.tmp"))
    again = _batch_in_process(cmd[3:])  # the command's refusal, without another interpreter start
    assert again.returncode == 2 and "--resume" in again.stderr  # a used --out is never overwritten
    resumed = _batch_in_process(cmd[3:] + ["--resume"])
    assert resumed.returncode == 0, resumed.stderr
    assert f"{4 - len(first)} ran, {len(first)} already done" in resumed.stdout
    after = {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in results.glob("*.json")}
    assert len(after) == 4
    assert all(after[name] == first[name] for name in first)  # the finished tasks did not run again
    assert len(read_csv(out / "results.csv")) == 4


def _spec(scenario: Path, **kw) -> dict:
    tasks, _ = make_tasks([scenario], [Settings(preset="unicycle", horizon=2, validate=False)])
    return {"task": tasks[0].to_dict(), "scenario_bytes": scenario.read_bytes(), "scenario_name": scenario.name,
            "keep": "none", **kw}


def test_limits_and_crashes_fail_the_task_with_a_reason(scenarios, tmp_path):
    scenario = next(scenarios.glob("*Overtake*.xml"))
    q = "strategy safe = control: A[] !collide() && !offroad()\nA<> goal() under safe\n"
    ok = run_task(_spec(scenario, queries=q))
    assert ok["status"] == "ok" and ok["verdict"] == "safe_goal_beyond_horizon"
    assert [x["verdict"] for x in ok["queries"]] == ["satisfied", "not satisfied"]  # as the plan found
    from commonupproad.batch.results import table

    columns, rows = table([ok])
    assert rows[0]["query_1"] == "satisfied" and "query_2_value" in columns
    slow = run_task(_spec(scenario, task_timeout=0.05))
    assert slow["status"] == "failed" and "timed out after 0.05 s" in slow["error"]
    big = run_task(_spec(scenario, memory_limit_mb=1.0))
    assert big["status"] == "failed" and "memory limit" in big["error"]
    running = tmp_path / "running"
    running.mkdir()

    def kill_the_task():
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            for marker in running.glob("*.json"):
                os.kill(json.loads(marker.read_text())["child_pid"], signal.SIGKILL)
                return
            time.sleep(0.005)

    killer = threading.Thread(target=kill_the_task, daemon=True)
    killer.start()
    spec = _spec(scenario, running_dir=str(running))
    spec["task"]["settings"]["validate"] = True  # long enough to be killed while it runs
    killed = run_task(spec)
    killer.join(5)
    assert killed["status"] == "failed" and "killed by SIGKILL" in killed["error"]
    broken = tmp_path / "broken.xml"
    broken.write_text("<commonRoad/>")
    spec = _spec(scenario)
    spec["scenario_bytes"] = broken.read_bytes()
    bad = run_task(spec)
    assert bad["status"] == "failed" and bad["error"].startswith("bad input")


def test_bad_batch_input_is_one_line_and_exit_2(scenarios, tmp_path, capsys):
    from commonupproad.cli import main

    bad_q = tmp_path / "bad.q"
    bad_q.write_text("E<> goal(\n")
    for args, cause in [((str(tmp_path / "missing"),), "does not exist"),
                        ((str(scenarios), "--preset", "nope"), "unknown preset"),
                        ((str(scenarios), "--horizon", "x"), "--horizon"),
                        ((str(scenarios), "--margin", "nan"), "--margin"),
                        ((str(scenarios), "--jobs", "0"), "--jobs"),
                        ((str(scenarios), "--queries", str(bad_q)), "1:"),
                        ((str(scenarios), "--cluster", "local", "--scheduler", "tcp://127.0.0.1:1"), "either")]:
        with pytest.raises(SystemExit) as exit_:
            main(["batch", *args, "--out", str(tmp_path / "o")])
        err = capsys.readouterr().err
        assert exit_.value.code == 2, (args, err)
        assert len(err.strip().splitlines()) == 1 and cause in err and "Traceback" not in err, (args, err)


class _FakeExecutor:
    """Loses every task (as a broken pool would), or fails to run it, without any process."""

    kind, workers, local = "fake", 2, True

    def __init__(self, exc, bystander: bool):
        self.exc, self._bystander, self.submitted = exc, bystander, 0

    def submit(self, fn, arg):
        import concurrent.futures as cf

        self.submitted += 1
        fut = cf.Future()
        fut.set_exception(self.exc)
        return fut

    def slots(self):
        return self.workers

    def lost(self, exc):
        from concurrent.futures.process import BrokenProcessPool

        return isinstance(exc, BrokenProcessPool)

    def bystander(self, fut, marker):
        return self._bystander

    def renew(self, fut):
        pass

    def close(self, kill=False):
        pass

    def describe(self):
        return "fake"


def test_lost_tasks_end_as_failed_and_other_errors_are_not_retried(scenarios, tmp_path):
    from concurrent.futures.process import BrokenProcessPool

    from commonupproad.batch.runner import FREE_RESUBMITS, RETRIES

    tasks, _ = make_tasks([scenarios], [UNICYCLE])
    for i, (exc, bystander, per_task, reason) in enumerate([
            (BrokenProcessPool("x"), False, 1 + RETRIES, "also when retried"),
            (BrokenProcessPool("x"), True, 1 + RETRIES + FREE_RESUBMITS, "also when retried"),  # never loops
            (RuntimeError("no such module"), False, 1, "could not run the task (RuntimeError: no such module)")]):
        ex = _FakeExecutor(exc, bystander)
        outcome = run_batch(tasks, tmp_path / str(i), ex, BatchOptions())
        assert ex.submitted == per_task * len(tasks)
        assert [r["status"] for r in outcome.records] == ["failed"] * len(tasks)
        assert all(reason in r["error"] for r in outcome.records) and outcome.exit_code == 1


def test_a_pool_broken_before_submission_returns_a_lost_future():
    from concurrent.futures.process import BrokenProcessPool

    pool = ProcessPool(1)
    try:
        def broken(*_a, **_k):
            raise BrokenProcessPool("a child process terminated abruptly")

        pool._pool.submit = broken
        fut = pool.submit(print, "never")
        assert fut.done() and pool.lost(fut.exception())
        pool.renew(fut)  # the runner replaces the broken pool and resubmits the task
        assert pool.submit(abs, -3).result(timeout=120) == 3
    finally:
        pool.close(kill=True)
