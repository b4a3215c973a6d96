"""Hostile command lines: a huge safety margin, simulations that would not fit in memory, a saveStrategy over
the scenario, and verify's time limit and query path. Each gives one line on stderr and exit 2, and the
inputs are left as they were."""
from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from scenario_mutations import run_cli  # noqa: E402

SAFE = "control: A[] !collide() && !offroad()"
SMALL_NETWORK = """<?xml version="1.0" encoding="utf-8"?>
<nta><declaration>int x = 0;</declaration>
<template><name>P</name><location id="a"><name>A</name></location><init ref="a"/>
<transition><source ref="a"/><target ref="a"/><label kind="guard">x &lt; 5</label>
<label kind="assignment">x = x + 1</label></transition></template>
<system>p = P();
system p;</system></nta>
"""


@pytest.fixture
def scenario(tmp_path):
    from commonupproad.scenario.demos import DEMOS

    return DEMOS["overtake"].write(tmp_path)


@pytest.fixture
def network(tmp_path):
    p = tmp_path / "small.xml"
    p.write_text(SMALL_NETWORK)
    return p


def _query(scenario, *queries):
    args = ["query", str(scenario), "--preset", "unicycle", "--horizon", "3"]
    for q in queries:
        args += ["-q", q]
    return run_cli(args)


@pytest.mark.parametrize("margin", ["1e308", "1001"])
def test_a_margin_beyond_a_kilometre_is_refused(tmp_path, margin):
    out_dir = tmp_path / "out"
    out = run_cli(["plan", "--demo", "--out", str(out_dir), "--quiet", "--margin", margin])
    assert out.clean_error and "safety margin" in out.stderr, out
    assert not out_dir.exists() or not any(out_dir.iterdir())


@pytest.mark.parametrize("query", ["simulate [<=MAXT; 999999999999] {x}", "E[<=MAXT; 999999999999] (max: x)"])
def test_a_simulation_too_large_for_memory_is_refused(scenario, query):
    out = _query(scenario, query)
    assert out.clean_error and "fewer runs" in out.stderr, out


def test_a_small_simulation_still_runs(scenario):
    out = _query(scenario, "simulate [<=MAXT; 3] {x}")
    assert out.code == 0 and "3 run(s)" in out.stdout, out


def test_save_strategy_never_writes_over_the_scenario(scenario):
    before = scenario.read_bytes()
    out = _query(scenario, f"strategy safe = {SAFE}", f'saveStrategy("{scenario}", safe)')
    assert out.clean_error and "not a strategy file" in out.stderr, out
    assert scenario.read_bytes() == before


def test_save_strategy_replaces_its_own_earlier_file(scenario, tmp_path):
    target = tmp_path / "safe.json"
    for _ in range(2):
        out = _query(scenario, f"strategy safe = {SAFE}", f'saveStrategy("{target}", safe)')
        assert out.code == 0, out
    assert target.read_text().startswith("{")
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


@pytest.mark.parametrize("query", ["simulate [<=10; 999999999999] {x}", "simulate [<=99999999999999; 2] {x}"])
def test_verify_refuses_a_simulation_too_large_for_memory(network, query):
    out = run_cli(["uppaal", "verify", str(network), "-q", query])
    assert out.clean_error and "fewer runs" in out.stderr, out


@pytest.mark.parametrize("limit", ["inf", "nan", "0", "-1"])
def test_verify_refuses_a_time_limit_that_is_not_a_positive_number(network, limit):
    out = run_cli(["uppaal", "verify", str(network), "-q", "E<> x == 5", "--time-limit", limit])
    assert out.clean_error and "--time-limit" in out.stderr, out


def test_verify_names_a_directory_given_as_query_file(network, tmp_path):
    out = run_cli(["uppaal", "verify", str(network), str(tmp_path)])
    assert out.clean_error and "not a file" in out.stderr, out


def test_an_interrupt_while_the_files_are_written_reports_the_plan_found(tmp_path, monkeypatch):
    import commonupproad.planning as planning

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(planning, "export_game", interrupted)
    out_dir = tmp_path / "out"
    out = run_cli(["plan", "--demo", "--out", str(out_dir), "--preset", "unicycle", "--horizon", "4",
                   "--period-steps", "8", "--planner", "single", "--no-gif", "--no-plots", "--no-validate",
                   "--quiet"])
    lines = [ln for ln in out.stderr.splitlines() if ln.strip()]
    assert out.code == 3 and len(lines) == 1, out
    assert lines[0].startswith("interrupted: inconclusive (the single planner's verdict was ") and "states" in lines[0]
    assert not (out_dir / "report.json").exists() and not (out_dir / "solution.xml").exists()


def test_python_dash_m_runs_the_command_line():
    import subprocess

    done = subprocess.run([sys.executable, "-m", "commonupproad", "plan", "--margin", "-1", "--demo", "--quiet"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 2 and done.stderr.strip().startswith("error: safety margin"), done


@pytest.mark.parametrize("target", ["same", "queries", "hard link"])
def test_convert_never_writes_over_its_input(scenario, tmp_path, target):
    before = scenario.read_bytes()
    if target == "same":
        out_path = scenario
    elif target == "queries":  # model.q beside --out model.xml is the scenario
        scenario = scenario.rename(tmp_path / "scenario.q")
        out_path = tmp_path / "scenario.xml"
    else:
        out_path = tmp_path / "linked.xml"
        os.link(scenario, out_path)
    out = run_cli(["convert", str(scenario), "--out", str(out_path)])
    assert out.clean_error and "over the input scenario" in out.stderr, out
    assert scenario.read_bytes() == before


def test_a_scenario_of_an_unsupported_version_is_named_without_the_reader_internals(scenario):
    scenario.write_text(scenario.read_text().replace('commonRoadVersion="2020a"', 'commonRoadVersion="1999a"'))
    out = run_cli(["info", str(scenario)])
    assert out.clean_error and "not supported" in out.stderr and "1999a" in out.stderr, out
    assert "AssertionError" not in out.stderr and "<CommonRoadFileReader" not in out.stderr


@pytest.mark.parametrize("command", [["critical", "--count", "1", "--time-limit"], ["batch", "--task-timeout"]])
@pytest.mark.parametrize("limit", ["inf", "nan", "0"])
def test_critical_and_batch_refuse_a_time_limit_that_is_not_a_positive_number(scenario, tmp_path, command, limit):
    out_dir = tmp_path / "out"
    out = run_cli([command[0], str(scenario), "--out", str(out_dir), *command[1:], limit])
    assert out.clean_error and "positive number of seconds" in out.stderr, out
    assert not out_dir.exists() or not any(out_dir.iterdir())


def test_a_period_longer_than_any_horizon_is_refused_before_the_scenario_loads(scenario, tmp_path):
    out = run_cli(["plan", str(scenario), "--out", str(tmp_path / "out"), "--period-steps", "9999999999999"])
    assert out.clean_error and "more than" in out.stderr, out  # one line: not even the load phase's
