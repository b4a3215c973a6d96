"""One set of options for `commonupproad plan`: the command line, the batch and the benchmark build them alike."""
from __future__ import annotations

import sys
from pathlib import Path

import click.testing
import pytest

from commonupproad import planning
from commonupproad.engine.receding import RecedingOptions
from commonupproad.errors import InputError
from commonupproad.game.options import preset
from commonupproad.planning import PLAN_STATE_BUDGET, PLAN_TIME_LIMIT, plan_options


def test_plan_options_default_to_continuous_time_and_the_receding_defaults():
    options, receding = plan_options()
    assert options.time == "continuous" and options.dynamics == "ks"
    assert receding == RecedingOptions(time_limit=PLAN_TIME_LIMIT)
    sampled, _ = plan_options(time="sampled")
    assert sampled.time == "sampled"
    paper, _ = plan_options(preset("paper"))  # a model without continuous checks keeps the time steps only
    assert paper.time == "sampled"
    _, r = plan_options(stage_horizon=4, commit_steps=2, brake=5.0, time_limit=60.0, rear_end="follower")
    assert (r.horizon, r.commit, r.brake, r.time_limit, r.rear_end) == (4, 2, 5.0, 60.0, "follower")
    with pytest.raises(InputError):
        plan_options(stage_horizon=2, commit_steps=3)
    with pytest.raises(InputError):
        plan_options(preset("paper"), time="continuous")


def test_the_command_line_plans_with_plan_options(tmp_path, monkeypatch):
    """`plan FILE` hands run_plan exactly the options of plan_options(), and its state budget and time limit
    are PLAN_STATE_BUDGET and PLAN_TIME_LIMIT: what benchmarks/planning.py plans with."""
    from commonupproad.cli import cli
    from commonupproad.scenario.demos import DEMOS

    seen = {}

    class Stop(Exception):
        pass

    def fake_run_plan(scenario, out, pid, options, limits, **kw):
        seen.update(options=options, receding=kw["receding"], limits=limits, planner=kw["planner"])
        raise Stop

    monkeypatch.setattr(planning, "run_plan", fake_run_plan)
    path = DEMOS["overtake"].write(tmp_path)
    result = click.testing.CliRunner().invoke(cli, ["plan", str(path), "--out", str(tmp_path / "o"), "--no-validate",
                                                    "--quiet"])
    assert isinstance(result.exception, Stop), result.output
    options, receding = plan_options()
    assert seen["options"] == options and seen["receding"] == receding and seen["planner"] == "auto"
    assert seen["limits"].max_states == PLAN_STATE_BUDGET and seen["limits"].time_limit == PLAN_TIME_LIMIT


def test_the_benchmark_plans_with_plan_options(monkeypatch):
    """benchmarks/planning.py's run_ours plans with the planner and the options `plan` uses."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    try:
        import planning as bench  # benchmarks/planning.py
    finally:
        sys.path.pop(0)
    import commonupproad.engine.planner as planner_mod

    seen = {}

    class Stop(Exception):
        pass

    def fake_make_planner(name, options, limits, ropts, *a, **kw):
        seen.update(name=name, options=options, ropts=ropts, limits=limits)
        raise Stop

    monkeypatch.setattr(planner_mod, "make_planner", fake_make_planner)
    monkeypatch.setattr(bench, "load_scale", lambda: 1.0)
    monkeypatch.setattr("commonupproad.scenario.load_task", lambda path: None)
    with pytest.raises(Stop):
        bench.run_ours(Path("unused.xml"), 1.0, time_limit=120.0)
    options, ropts = plan_options(time_limit=120.0)
    assert seen["name"] == "auto" and seen["options"] == options and seen["ropts"] == ropts
    assert seen["options"].time == "continuous" and seen["limits"].max_states == PLAN_STATE_BUDGET
    import inspect

    assert inspect.signature(bench.run_ours).parameters["time_limit"].default == PLAN_TIME_LIMIT
