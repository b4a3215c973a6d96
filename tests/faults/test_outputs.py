"""Outputs that cannot lie: the output folder as a transaction, inputs never overwritten, signals at every
phase of ``plan``, two runs into one folder."""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from commonupproad.errors import InputError
from commonupproad.outputs import MANIFEST, PARTIAL_PREFIX, OutputTransaction, write_text_atomic

FAST = ["--quiet", "--no-gif", "--no-plots", "--no-validate"]
SHORT = ["--planner", "single", "--horizon", "5"]  # a short game: a complete run in little time


def _command() -> list[str]:
    exe = shutil.which("commonupproad")
    return [exe] if exe else [sys.executable, "-m", "commonupproad.cli"]


def _env() -> dict:
    env = dict(os.environ)
    src = str(Path(__file__).resolve().parents[2] / "src")
    env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
    return env


def assert_consistent(out: Path, before: dict[str, bytes] | None = None) -> str:
    """The folder holds either the previous contents or one complete run: no staging folder, no temporary
    file, every file the manifest and the report name present, the report readable."""
    assert not [p for p in out.iterdir() if p.name.startswith(PARTIAL_PREFIX)], list(out.iterdir())
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")], list(out.iterdir())
    manifest = out / MANIFEST
    now = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file() and p.name != MANIFEST}
    if before is not None and now == before:
        return "unchanged"
    assert manifest.is_file(), sorted(now)
    files = json.loads(manifest.read_text())["files"]
    for name in files:
        assert (out / name).is_file(), name
    report = json.loads((out / "report.json").read_text())
    for path in report["outputs"].values():
        assert Path(path).is_file(), path
        assert Path(path).parent == out
    return "complete"


# --------------------------------------------------------------------------- the module on its own
def test_transaction_commits_together_and_aborts_cleanly(tmp_path):
    out = tmp_path / "out"
    with OutputTransaction(out) as tx:
        (tx.staging / "report.json").write_text("{}")
        (tx.staging / "solution.xml").write_text("<a/>")
        assert not (out / "report.json").exists()
    assert sorted(p.name for p in out.iterdir()) == sorted([MANIFEST, "report.json", "solution.xml"])
    with pytest.raises(InputError, match="another run"):
        OutputTransaction(out).begin()
    tx = OutputTransaction(out, overwrite=True)
    staging = tx.begin()
    (staging / "report.json").write_text('{"new": 1}')
    tx.abort()
    assert (out / "report.json").read_text() == "{}" and (out / "solution.xml").exists()
    assert not [p for p in out.iterdir() if p.name.startswith(PARTIAL_PREFIX)]
    with OutputTransaction(out, overwrite=True) as tx:  # a new run: the old solution does not stay beside it
        (tx.staging / "report.json").write_text('{"new": 2}')
    assert not (out / "solution.xml").exists() and (out / "report.json").read_text() == '{"new": 2}'


def test_input_is_never_an_output(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "scenario_with_plan.xml").write_text("<commonRoad/>")
    link = tmp_path / "link.xml"
    os.link(out / "scenario_with_plan.xml", link)  # the same inode under another name
    for src in (out / "scenario_with_plan.xml", link):
        with pytest.raises(InputError, match="over its own input"):
            OutputTransaction(out, [src], overwrite=True).begin()


def test_a_locked_folder_is_refused(tmp_path):
    out = tmp_path / "out"
    first = OutputTransaction(out)
    first.begin()
    try:
        with pytest.raises(InputError, match="another run is writing"):
            OutputTransaction(out, overwrite=True).begin()
    finally:
        first.abort()


def test_check_refuses_as_begin_does_and_writes_nothing(tmp_path):
    missing = tmp_path / "missing"
    OutputTransaction(missing).check()  # a folder still to be made is no refusal
    assert not missing.exists()
    out = tmp_path / "out"
    out.mkdir()
    (out / "solution.xml").write_text("<a/>")
    with pytest.raises(InputError, match="another run"):
        OutputTransaction(out).check()
    OutputTransaction(out, overwrite=True).check()
    first = OutputTransaction(out, overwrite=True)
    first.begin()
    try:
        with pytest.raises(InputError, match="another run is writing"):
            OutputTransaction(out, overwrite=True).check()
    finally:
        first.abort()
    assert sorted(p.name for p in out.iterdir()) == ["solution.xml"]
    (tmp_path / "file").write_text("")
    with pytest.raises(InputError, match="not a directory"):
        OutputTransaction(tmp_path / "file").check()


def test_write_text_atomic_leaves_no_temporary(tmp_path):
    p = write_text_atomic(tmp_path / "a.txt", "x" * 1000)
    assert p.read_text() == "x" * 1000 and [q.name for q in tmp_path.iterdir()] == ["a.txt"]


# --------------------------------------------------------------------------- plan end to end
def _plan(args, timeout=900):
    return subprocess.run(_command() + ["plan", *args], capture_output=True, text=True, timeout=timeout,
                          env=_env())


def _plan_in_process(args) -> subprocess.CompletedProcess:
    """``plan ARGS`` through the console entry point in this process: the same parsing, refusals and exit codes
    as the command, without an interpreter start per run (the signal tests run the real command)."""
    import contextlib
    import io

    from commonupproad.cli import main

    out, err, code = io.StringIO(), io.StringIO(), 0
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            main(["plan", *args])
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    return subprocess.CompletedProcess(["plan", *args], code, out.getvalue(), err.getvalue())


def test_plan_refuses_its_own_output_as_input_and_another_runs_folder(tmp_path):
    out = tmp_path / "out"
    first = _plan_in_process(["--demo", "--out", str(out), *FAST, *SHORT])
    assert first.returncode == 0, first.stderr
    assert_consistent(out)
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file() and p.name != MANIFEST}
    again = _plan_in_process(["--demo", "--out", str(out), *FAST, *SHORT])
    assert again.returncode == 2 and "--overwrite" in again.stderr and len(again.stderr.splitlines()) == 1
    own = _plan_in_process([str(out / "scenario_with_plan.xml"), "--out", str(out), "--overwrite", *FAST, *SHORT])
    assert own.returncode == 2 and "own input" in own.stderr, own.stderr
    assert assert_consistent(out, before) == "unchanged"


def test_a_refused_demo_writes_nothing(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "report.json").write_text("{}")  # another run's file
    refused = _plan_in_process(["--demo", "--out", str(out), *FAST])
    assert refused.returncode == 2 and "--overwrite" in refused.stderr, refused.stderr
    assert sorted(p.name for p in out.iterdir()) == ["report.json"]  # no demo scenario written into it


@pytest.mark.slow
def test_two_concurrent_runs_into_one_folder_do_not_mix(tmp_path):
    out = tmp_path / "out"
    procs = [subprocess.Popen(_command() + ["plan", "--demo", "--out", str(out), "--overwrite", *FAST],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env())
             for _ in range(2)]
    results = [p.communicate(timeout=900) + (p.returncode,) for p in procs]
    codes = sorted(r[2] for r in results)
    assert codes in ([0, 0], [0, 2]), results  # one after the other, or the second refused while locked
    for _, err, code in results:
        if code == 2:
            assert "another run is writing" in err
        assert "Traceback" not in err
    assert_consistent(out)


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
@pytest.mark.parametrize("delay", [0.6, 1.5, 4.0, 8.0, 15.0])
def test_signals_at_every_phase_of_plan(tmp_path, signum, delay):
    """Start-up, loading, solving, writing: the run ends with one line and exit 3 (or finished), and the
    folder holds the previous run's files or one complete new run. (The first ~0.2 s are the interpreter's
    own start-up, site-packages' .pth files included, before any line of the package runs.)"""
    out = tmp_path / "out"
    seed = _plan(["--demo", "--out", str(out), *FAST])
    assert seed.returncode == 0, seed.stderr
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file() and p.name != MANIFEST}
    proc = subprocess.Popen(_command() + ["plan", "--demo", "--out", str(out), "--overwrite", "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env())
    time.sleep(delay)
    proc.send_signal(signum)
    text, err = proc.communicate(timeout=900)
    assert "Traceback" not in err, err
    if proc.returncode != 0:
        assert proc.returncode in (3, 130, 143), (proc.returncode, err)
        # interrupted outside the engine: one line on stderr; inside it: the engine stops with its
        # statistics and the report's "inconclusive" verdict is printed as on any other stop
        last = err.strip().splitlines()[-1:]
        assert (last and last[0].startswith("interrupted: inconclusive")
                or "inconclusive: stopped by interrupt" in text), (text, err)
    assert_consistent(out, before)


def test_written_scenarios_do_not_depend_on_the_hash_seed(tmp_path):
    """The demo file and the scenario with the plan have the same bytes in every process (CommonRoad's
    tags are a set, whose order follows Python's string hash seed)."""
    code = ("import sys; from commonupproad.scenario.demos import write_demo; "
            "print(write_demo('overtake', sys.argv[1]))")
    files = []
    for seed in ("1", "2", "3"):
        env = {**_env(), "PYTHONHASHSEED": seed}
        out = tmp_path / seed
        done = subprocess.run([sys.executable, "-c", code, str(out)], env=env, capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
        files.append(Path(done.stdout.strip()).read_bytes())
    assert files[0] == files[1] == files[2]
