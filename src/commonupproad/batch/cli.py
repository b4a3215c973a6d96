"""``commonupproad batch``: plan every planning problem of many scenario files under a grid of settings."""
from __future__ import annotations

import sys
from pathlib import Path
from typing import Optional

import click

from ..errors import InputError


def _values(option: str, given: tuple[str, ...], kind):
    """A swept option: repeated and/or comma-separated values, in order, without duplicates."""
    out = []
    for text in given:
        for item in text.split(","):
            item = item.strip()
            if not item:
                continue
            if kind is int and item == "auto":
                v = None
            else:
                try:
                    v = kind(item)
                except ValueError:
                    raise InputError(f"{option} takes {kind.__name__} values, comma-separated or repeated "
                                     f"(got {item!r})") from None
            if v not in out:
                out.append(v)
    return out


def _lists(option: str, given: tuple[str, ...]):
    """A swept list option: each occurrence is one comma-separated list of numbers."""
    out = []
    for text in given:
        try:
            v = tuple(float(x) for x in text.split(",") if x.strip())
        except ValueError:
            raise InputError(f"{option} takes comma-separated numbers per occurrence (got {text!r})") from None
        if not v:
            raise InputError(f"{option} needs at least one number")
        if v not in out:
            out.append(v)
    return out


SWEEP = dict(multiple=True, metavar="V[,V...]")


@click.command()
@click.argument("inputs", nargs=-1, required=True, metavar="SCENARIO_OR_DIR...")
@click.option("--out", "out", required=True, type=click.Path(path_type=Path),
              help="Directory for results/TASK.json, plans/TASK/, results.csv, summary.md and summary.png.")
@click.option("--jobs", "-j", type=int, default=None, help="Worker processes (default: the machine's cores).")
@click.option("--scheduler", default=None, metavar="tcp://HOST:PORT", help="Run on this Dask scheduler.")
@click.option("--cluster", default=None, type=click.Choice(["local"]),
              help="local: start a Dask LocalCluster of --jobs workers on 127.0.0.1.")
@click.option("--first", is_flag=True, help="Only the first planning problem of each file.")
@click.option("--planning-problem", "planning_problems", type=int, multiple=True,
              help="Only these planning problem ids (repeatable).")
@click.option("--preset", "presets", help="Game presets to sweep: default, paper, unicycle.", **SWEEP)
@click.option("--horizon", "horizons", help="Horizons (periods) to sweep; auto: the plan default.", **SWEEP)
@click.option("--period-steps", "period_steps", help="Scenario time steps per period, to sweep.", **SWEEP)
@click.option("--margin", "margins", help="Safety margins (m) to sweep.", **SWEEP)
@click.option("--collision", "collisions", help="Collision tests to sweep: exact, circles, centre-distance.", **SWEEP)
@click.option("--opponents", "opponents", help="Opponents to sweep: replay, nondeterministic.", **SWEEP)
@click.option("--time", "times", help="Time semantics to sweep: continuous, sampled (default: continuous where "
              "the model supports it, as plan).", **SWEEP)
@click.option("--planner", "planners", help="Planners to sweep: auto, single, receding.", **SWEEP)
@click.option("--engine", "engines", help="Engines to sweep: synthesis.", **SWEEP)
@click.option("--accelerations", multiple=True, metavar="A,B,...",
              help="Controller accelerations (m/s^2); repeat to sweep several grids.")
@click.option("--steering-rates", multiple=True, metavar="S,T,...", help="KS steering rates (rad/s); repeatable.")
@click.option("--yaw-rates", multiple=True, metavar="W,V,...", help="Unicycle yaw rates (rad/s); repeatable.")
@click.option("--commit-steps", "commit_steps", help="Receding planner: periods committed per stage.", **SWEEP)
@click.option("--stage-horizon", "stage_horizons", help="Receding planner: periods per stage.", **SWEEP)
@click.option("--brake", "brakes", help="Receding planner: fail-safe deceleration (m/s^2).", **SWEEP)
@click.option("--rear-end", "rear_ends", help="Receding planner's rear-end rule to sweep: strict, follower.", **SWEEP)
@click.option("--state-budget", type=int, default=5_000_000, show_default=True, help="Max states per task.")
@click.option("--time-limit", type=float, default=300.0, show_default=True,
              help="Max solving time per task (s); the task is then inconclusive.")
@click.option("--task-timeout", type=float, default=900.0, show_default=True,
              help="Hard limit per task (s): the task is killed and recorded as failed.")
@click.option("--memory-limit", "memory_limit", type=float, default=None, metavar="MB",
              help="Memory limit per task (resident MB): the task is killed and recorded as failed.")
@click.option("--queries", "query_file", type=click.Path(path_type=Path), default=None,
              help="A verifyta .q file answered on every task's game.")
@click.option("--no-validate", is_flag=True, help="Skip the drivability checker.")
@click.option("--keep", type=click.Choice(["none", "solution", "all"]), default="solution", show_default=True,
              help="Outputs kept per task in plans/TASK/: solution and scenario files and reports, or all.")
@click.option("--gif", is_flag=True, help="Render plan.gif per task (with --keep all).")
@click.option("--plots", is_flag=True, help="Render the plan's plots per task (with --keep all).")
@click.option("--resume", is_flag=True, help="Skip the tasks whose results exist in --out.")
@click.option("--quiet", is_flag=True, help="No progress bar.")
def batch(inputs, out, jobs, scheduler, cluster, first, planning_problems, presets, horizons, period_steps,
          margins, collisions, opponents, times, planners, engines, accelerations, steering_rates, yaw_rates,
          commit_steps, stage_horizons, brakes, rear_ends, state_budget, time_limit, task_timeout, memory_limit,
          query_file, no_validate, keep, gif, plots, resume, quiet) -> int:
    """Plan every planning problem of SCENARIO_OR_DIR... (files, or directories searched for *.xml) under
    every combination of the swept settings, on a local process pool or a Dask cluster.

    Exit codes: 0 every task planned (whatever its verdict), 1 some tasks failed (crashed, killed, timed
    out, bad input), 2 bad input of the batch, 3 interrupted (rerun with --resume).
    """
    from .executors import default_jobs, make_executor
    from .runner import BatchOptions, run_batch
    from .tasks import Settings, check_settings, make_tasks, settings_grid

    if jobs is not None and jobs < 1:
        raise InputError(f"--jobs must be at least 1 (got {jobs})")
    if task_timeout is not None and not 0 < task_timeout < float("inf"):
        raise InputError(f"--task-timeout must be a positive number of seconds (got {task_timeout})")
    if memory_limit is not None and not memory_limit > 0:
        raise InputError(f"--memory-limit must be positive (got {memory_limit})")
    if (gif or plots) and keep != "all":
        raise InputError("--gif and --plots need --keep all (otherwise they would be rendered and dropped)")
    sweeps = {
        "preset": _values("--preset", presets, str), "horizon": _values("--horizon", horizons, int),
        "period_steps": _values("--period-steps", period_steps, int), "margin": _values("--margin", margins, float),
        "collision": _values("--collision", collisions, str), "opponents": _values("--opponents", opponents, str),
        "time": _values("--time", times, str), "planner": _values("--planner", planners, str), "engine": _values("--engine", engines, str),
        "accelerations": _lists("--accelerations", accelerations),
        "steering_rates": _lists("--steering-rates", steering_rates),
        "yaw_rates": _lists("--yaw-rates", yaw_rates),
        "commit_steps": _values("--commit-steps", commit_steps, int),
        "stage_horizon": _values("--stage-horizon", stage_horizons, int),
        "brake": _values("--brake", brakes, float), "rear_end": _values("--rear-end", rear_ends, str),
    }
    grid = settings_grid(Settings(state_budget=state_budget, time_limit=time_limit, validate=not no_validate),
                         sweeps)
    from .adapter import plan_options

    for s in grid:
        check_settings(s)
        plan_options(s)  # the plan's own option checks, before anything runs
    queries = None
    if query_file is not None:
        from ..query.runner import collect_queries

        collect_queries([], query_file)  # parse errors name the line and column, before anything runs
        queries = query_file.read_text(encoding="utf-8")
        if any(s.engine != "synthesis" for s in grid):
            raise InputError("--queries needs the synthesis engine")
    tasks, notes = make_tasks(inputs, grid, first=first, planning_problems=planning_problems or None)
    for note in notes:
        click.echo(f"note: {note}", err=True)
    options = BatchOptions(task_timeout=task_timeout, memory_limit_mb=memory_limit, queries=queries, keep=keep,
                           gif=gif, plots=plots, resume=resume, progress=not quiet and sys.stderr.isatty())
    from .runner import prepare_out

    prepare_out(out, resume, tasks)  # refuse a used --out before starting any worker
    executor = make_executor(jobs or default_jobs(), scheduler=scheduler, cluster=cluster)
    outcome = run_batch(tasks, out, executor, options, command=["commonupproad", "batch", *sys.argv[2:]])
    click.echo(outcome.to_text(executor.describe()))
    return outcome.exit_code
