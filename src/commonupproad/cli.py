"""The ``commonupproad`` command line.

Exit codes: 0 success (a safe plan was written), 1 no safe plan exists in the
game, 2 bad input (one line on stderr, no traceback), 3 inconclusive (a limit
or Ctrl-C stopped the search), 4 a plan safe only under a stated assumption
(``--rear-end follower``), 70 internal error.

``--help`` and ``--version`` must stay fast, so this module imports only the
standard library, click and :mod:`commonupproad.errors` at the top. Each command
imports what it needs inside its function body. A command defined in another
module is registered in ``LAZY_COMMANDS`` (name -> ``"module:attribute"``, with
its one-line help) and is imported only when it runs or its own ``--help`` is
asked for. ``tests/test_cli_startup.py`` checks that no heavy library
(numpy, numba, commonroad, matplotlib, shapely) is imported by ``--help``.
"""
from __future__ import annotations

import importlib
import json
import os
import sys
import time
import traceback
import warnings
from pathlib import Path
from typing import Optional

import click

from .errors import InputError

#: commands defined in other modules: name -> (``"module:attribute"``, one-line help shown by ``--help``)
LAZY_COMMANDS: dict[str, tuple[str, str]] = {
    "experiments": ("commonupproad.experiments.cli:experiments",
                    "Reproduce the paper's experiments."),
    "batch": ("commonupproad.batch.cli:batch",
              "Plan every planning problem of many scenario files under a grid of settings."),
}


class LazyGroup(click.Group):
    """A click group whose ``LAZY_COMMANDS`` are imported on first use, not when the CLI starts."""

    def __init__(self, *args, lazy_commands: Optional[dict[str, tuple[str, str]]] = None, **kwargs):
        super().__init__(*args, **kwargs)
        self.lazy_commands = dict(lazy_commands or {})

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted({*super().list_commands(ctx), *self.lazy_commands})

    def get_command(self, ctx: click.Context, name: str) -> Optional[click.Command]:
        if name in self.lazy_commands and name not in self.commands:
            module, attribute = self.lazy_commands[name][0].split(":")
            self.add_command(getattr(importlib.import_module(module), attribute), name)
        return super().get_command(ctx, name)

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        """The command list of ``--help``; lazy commands show their registered help without being imported."""
        rows = []
        for name in self.list_commands(ctx):
            if name in self.commands:
                cmd = self.commands[name]
                if cmd.hidden:
                    continue
                rows.append((name, cmd.get_short_help_str(formatter.width - 6 - len(name))))
            else:
                rows.append((name, self.lazy_commands[name][1]))
        if rows:
            with formatter.section("Commands"):
                formatter.write_dl(rows)

EXIT_BAD_INPUT = 2
EXIT_INTERNAL = 70
#: random seeds: the non-negative 64-bit integers (numpy's generators refuse negative ones)
SEED = click.IntRange(0, 2 ** 63 - 1)
#: largest magnitude of an acceleration (m/s^2), yaw rate or steering rate (rad/s) on the command line
MAX_INPUT = 1e3


def _command_started() -> float:
    """``time.perf_counter()`` time at which the command started: the process's start when this process is
    the ``commonupproad`` command (so a time limit covers interpreter start-up and imports too), else now."""
    now = time.perf_counter()
    if Path(sys.argv[0]).name != "commonupproad" or not sys.platform.startswith("linux"):
        return now
    try:
        import os

        with open("/proc/self/stat", encoding="ascii") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        age = time.clock_gettime(time.CLOCK_BOOTTIME) - int(fields[19]) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError, AttributeError):
        return now
    return now - age if 0.0 <= age < 3600.0 else now


def _remove_written(paths: list[Path]) -> None:
    """Remove the files (and then the folders, when empty) a command wrote before a run that did not end."""
    for path in paths:
        try:
            if path.is_dir():
                path.rmdir()
            else:
                path.unlink()
        except OSError:
            pass


def _start_checker():
    """The drivability checker loading in a forked process from the command's first moment (its imports take
    about as long as the command's own, on the other CPU), or None where no process can be forked.  It ends
    with the command (click closes it with the command's context)."""
    from .commonroad.validation import PreparedValidation

    try:
        checker = PreparedValidation()
    except (OSError, AssertionError):  # no process to spare: run_plan loads it when needed
        return None
    click.get_current_context().call_on_close(checker.close)
    return checker


def _fail(message: str) -> None:
    raise InputError(message)


def _floats(option: str, text: Optional[str]) -> Optional[tuple[float, ...]]:
    if text is None:
        return None
    try:
        values = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        _fail(f"{option} takes comma-separated numbers (got {text!r})")
    if not values:
        _fail(f"{option} needs at least one number")
    bad = [v for v in values if not abs(v) <= MAX_INPUT]
    if bad:
        _fail(f"{option} takes finite numbers of magnitude at most {MAX_INPUT:g} (got {bad[0]})")
    return values


def _print_version(ctx, param, value) -> None:
    """``--version``: the package version (importlib.metadata is loaded only here, not for ``--help``)."""
    if not value or ctx.resilient_parsing:
        return
    from . import __version__

    click.echo(f"commonupproad, version {__version__}")
    ctx.exit()


@click.group(cls=LazyGroup, lazy_commands=LAZY_COMMANDS, context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--version", is_flag=True, expose_value=False, is_eager=True, callback=_print_version,
              help="Show the version and exit.")
@click.option("--debug", is_flag=True, hidden=True, help="Show tracebacks of internal errors.")
@click.pass_context
def cli(ctx: click.Context, debug: bool) -> None:
    """Formally verified motion planning on CommonRoad scenarios (UPPAAL-style timed games)."""
    ctx.obj = {"debug": debug}


@cli.command()
@click.argument("scenario", type=click.Path(path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
def info(scenario: Path, as_json: bool) -> None:
    """Summarise SCENARIO: lanelets, obstacles, planning problems, goals, dt, prediction horizon."""
    from .scenario.summary import summarize

    summary = summarize(scenario)
    click.echo(json.dumps(_json_safe(summary.to_dict()), indent=2, allow_nan=False) if as_json
               else summary.to_text())


def _json_safe(value):
    """Strict JSON: a non-finite number (an unbounded interval end) becomes the string "inf", "-inf" or "nan"."""
    import math

    if isinstance(value, float) and not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    return value


@cli.command()
@click.argument("scenario", required=False, type=click.Path(path_type=Path))
@click.option("--demo", is_flag=True, help="Plan on a demo scenario authored by the project.")
@click.option("--demo-name", default=None, help="Which demo (overtake, tjunction, crossing); implies --demo.")
@click.option("--out", "out", default="plan-out", show_default=True, type=click.Path(path_type=Path),
              help="Directory for scenario_with_plan.xml, solution.xml, plan.gif, report.json.")
@click.option("--planning-problem", "planning_problem", type=int, default=None,
              help="Planning problem id (default: the first in the file).")
@click.option("--preset", default=None, help="Game preset: default (KS, 9 actions), paper, unicycle (3 accelerations x 3 yaw rates).")
@click.option("--horizon", type=int, default=None, help="Number of periods to plan (the paper's MAXT).")
@click.option("--period-steps", type=int, default=None, help="Scenario time steps per period.")
@click.option("--margin", type=float, default=None, help="Safety margin around obstacles (m).")
@click.option("--collision", type=click.Choice(["exact", "circles", "centre-distance"]), default=None,
              help="Collision test: exact (separating axes), circles (circle cover), centre-distance (the circle centres of both vehicles within a threshold).")
@click.option("--opponents", type=click.Choice(["replay", "nondeterministic"]), default=None,
              help="Other vehicles replay their predictions, or choose moves along their paths.")
@click.option("--time", "time_mode", type=click.Choice(["continuous", "sampled"]), default=None,
              help="continuous: also check the swept areas between time steps (default where the model "
                   "supports it: KS/unicycle, exact collision, replayed obstacles); sampled: the time steps only.")
@click.option("--accelerations", default=None, metavar="A,B,...",
              help="Controller accelerations in m/s^2, e.g. -3,0,2.")
@click.option("--yaw-rates", default=None, metavar="W,V,...",
              help="Yaw rates in rad/s (unicycle models), e.g. -0.3,0,0.3.")
@click.option("--steering-rates", default=None, metavar="S,T,...",
              help="Steering rates in rad/s (KS model), e.g. -0.4,0,0.4.")
@click.option("--state-budget", type=int, default=5_000_000, show_default=True, help="Max states to store.")
@click.option("--time-limit", type=float, default=300.0, show_default=True,
              help="Max solving time (s), counted from the command's start.")
@click.option("--no-gif", is_flag=True, help="Do not render plan.gif.")
@click.option("--mp4", is_flag=True, help="Also write plan.mp4 (the animation as H.264; needs imageio-ffmpeg or ffmpeg).")
@click.option("--no-validate", is_flag=True, help="Skip the drivability checker's validation of the solution.")
@click.option("--no-plots", is_flag=True, help="Skip overview.png, profile.png and heatmap.png.")
@click.option("--fan", is_flag=True, help="Also write fan.gif: sampled safe runs of the strategy moving as ghosts "
                                         "(opt-in: about as costly as plan.gif; the overview shows the runs).")
@click.option("--json", "as_json", is_flag=True, help="Print the JSON report to stdout.")
@click.option("--quiet", is_flag=True, help="No progress: no bars on a terminal, no per-phase lines on stderr.")
@click.option("--planner", type=click.Choice(["auto", "single", "receding"]), default="auto", show_default=True,
              help="receding: chain safe strategies with fail-safe terminal states; single: one horizon; "
                   "auto: receding when the goal lies beyond one horizon.")
@click.option("--commit-steps", type=int, default=None,
              help="Receding planner: periods committed per stage (default 1).")
@click.option("--stage-horizon", type=int, default=None, help="Receding planner: periods per stage (default 3).")
@click.option("--brake", type=float, default=None,
              help="Receding planner: fail-safe deceleration in m/s^2 (default 0.8 a_max of the vehicle).")
@click.option("--overwrite", is_flag=True, help="Replace the files of a previous run in --out (else refused).")
@click.option("--rear-end", type=click.Choice(["strict", "follower"]), default="strict", show_default=True,
              help="Receding planner: strict counts every collision, vehicles from behind too; follower assumes "
                   "vehicles from behind keep their distance (verdict safe_under_assumption, exit code 4).")
def plan(scenario: Optional[Path], demo: bool, demo_name: Optional[str], out: Path,
         planning_problem: Optional[int], preset: Optional[str], horizon: Optional[int],
         period_steps: Optional[int], margin: Optional[float], collision: Optional[str], opponents: Optional[str],
         accelerations: Optional[str], yaw_rates: Optional[str], steering_rates: Optional[str], state_budget: int,
         time_limit: float, no_gif: bool, no_validate: bool, no_plots: bool, as_json: bool, quiet: bool,
         planner: str = "auto", commit_steps: Optional[int] = None, stage_horizon: Optional[int] = None,
         brake: Optional[float] = None, rear_end: str = "strict", time_mode: Optional[str] = None,
         overwrite: bool = False, mp4: bool = False, fan: bool = False) -> int:
    """Find a safe plan on SCENARIO (or --demo) and write it back as CommonRoad files and a GIF."""
    started = _command_started()  # the time limit counts from here: loading and route planning included
    from .outputs import OutputTransaction

    OutputTransaction(out, overwrite=overwrite).check()  # a folder that would be refused: before any other work
    checker = None if no_validate else _start_checker()  # loads beside this process's imports
    from .engine.explore import Limits
    from .game.options import preset as make_preset
    from .planning import prepare_output_dir, run_plan
    from .scenario.demos import DEFAULT_DEMO, DEMOS, write_demo

    demo = demo or demo_name is not None
    if demo and scenario is not None:
        _fail("give either SCENARIO or --demo, not both")
    if not demo and scenario is None:
        _fail("give a SCENARIO file or --demo")
    if state_budget < 1:
        _fail(f"--state-budget must be at least 1 (got {state_budget})")
    if not 0 < time_limit < float("inf"):
        _fail(f"--time-limit must be a positive number of seconds (got {time_limit})")
    if brake is not None and not 0 < brake <= MAX_INPUT:
        _fail(f"--brake must be a positive deceleration of at most {MAX_INPUT:g} m/s^2 (got {brake})")
    if mp4 and no_gif:
        _fail("--mp4 writes the animation as video: not with --no-gif")
    if fan and no_plots:
        _fail("--fan is one of the pictures: not with --no-plots")
    acc = _floats("--accelerations", accelerations)
    yaw = _floats("--yaw-rates", yaw_rates)
    steer = _floats("--steering-rates", steering_rates)
    name = None
    if demo:
        name = demo_name or DEFAULT_DEMO
        if name not in DEMOS:
            _fail(f"unknown demo {name!r} (known: {', '.join(DEMOS)})")
    progress = not quiet and not as_json and sys.stderr.isatty()
    game = dict(DEMOS[name].game) if demo else {}
    demo_preset = game.pop("preset", "default")
    if preset is not None and preset != demo_preset:
        game = {}  # another preset: the demo's tuning does not apply
    base = make_preset(preset or demo_preset, **game)
    inputs = _inputs(base.dynamics, acc, yaw, steer, base.inputs)
    options = base.with_(horizon=horizon, period_steps=period_steps, safety_margin=margin, collision=collision,
                         opponents=opponents, inputs=inputs,
                         action_names=() if inputs is not None else None).validate()
    from .planning import plan_options

    options, receding = plan_options(options, time_mode, stage_horizon=stage_horizon, commit_steps=commit_steps,
                                     brake=brake, time_limit=time_limit, rear_end=rear_end)
    limits = Limits(max_states=state_budget, time_limit=time_limit, progress=progress,
                    deadline=started + time_limit)
    written: list[Path] = []  # what the demo wrote before the run: removed again when the run does not end
    if demo:  # options are valid, and the folder would not be refused: only now write anything
        if not out.exists():
            written.append(out)
        before = set(out.iterdir()) if out.is_dir() else set()
        scenario = write_demo(name, prepare_output_dir(out))
        if scenario not in before:
            written.insert(0, scenario)
    from .progress import Progress

    try:
        with Progress.for_cli(quiet, total=4 + (not no_validate) + (not no_gif) + (not no_plots)) as phases:
            report = run_plan(scenario, out, planning_problem, options, limits, gif=not no_gif,
                              validate=not no_validate, plots=not no_plots, planner=planner, receding=receding,
                              progress=phases, overwrite=overwrite, mp4=mp4, fan=fan, checker=checker)
            phases.finish(report.seconds.get("total"))
    except BaseException:  # interrupted or failed: the folder is left as it was, the demo's scenario included
        _remove_written(written)
        raise
    click.echo(report.to_json() if as_json else report.to_text())
    return report.exit_code


@cli.command()
@click.argument("scenario", required=False, type=click.Path(path_type=Path))
@click.argument("query_text", required=False, metavar="[QUERY]")
@click.option("--demo-name", default=None, help="Use a demo scenario (overtake, tjunction, crossing) instead of SCENARIO.")
@click.option("-q", "--query", "queries", multiple=True, help="A UPPAAL query (repeatable; as QUERY).")
@click.option("--queries", "--file", "query_file", type=click.Path(path_type=Path), default=None,
              help="A verifyta .q file (one query per line; strategies are named and reused).")
@click.option("--planning-problem", "planning_problem", type=int, default=None, help="Planning problem id.")
@click.option("--preset", default=None, help="Game preset: default, paper, unicycle.")
@click.option("--horizon", type=int, default=None, help="Number of periods (the paper's MAXT).")
@click.option("--period", "--period-steps", "period_steps", type=int, default=None,
              help="Period in scenario time steps.")
@click.option("--opponents", type=click.Choice(["replay", "nondeterministic"]), default=None)
@click.option("--collision", type=click.Choice(["exact", "circles", "centre-distance"]), default=None,
              help="Collision test: exact (separating axes), circles (circle cover), centre-distance (the circle centres of both vehicles within a threshold); default: the preset's.")
@click.option("--time", "time_mode", type=click.Choice(["continuous", "sampled"]), default="sampled",
              show_default=True, help="continuous: collide()/offroad() also on the swept areas between time steps.")
@click.option("--backend", type=click.Choice(["engine", "verifyta"]), default="engine", show_default=True,
              help="engine: the embedded engine; verifyta: export the model and run UPPAAL's verifyta.")
@click.option("--verifyta", "verifyta_exe", default=None,
              help="The verifyta executable (default: $UPPAAL_VERIFYTA, $VERIFYTA or PATH).")
@click.option("--state-budget", type=int, default=5_000_000, show_default=True, help="Max states to store.")
@click.option("--time-limit", type=float, default=300.0, show_default=True,
              help="Max solving time (s) of all the queries, counted from the command's start.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object per query (JSON lines).")
@click.option("--learn", is_flag=True,
              help="minE/maxE learn a QTree (UPPAAL Stratego's method) instead of the exact DP.")
@click.option("--good-runs", type=int, default=None, help="Learning: goal-reaching runs per iteration.")
@click.option("--total-runs", type=int, default=None, help="Learning: max runs per iteration.")
@click.option("--runs-pr-state", "runs_per_state", type=int, default=None,
              help="Learning: samples per half before a leaf splits.")
@click.option("--eval-runs", type=int, default=None, help="Learning: evaluation runs per iteration.")
@click.option("--max-iterations", type=int, default=None, help="Learning: iterations.")
@click.option("--reset-no-better", type=int, default=None, help="Learning: iterations without improvement "
              "before returning to the best strategy.")
@click.option("--max-reset-learning", type=int, default=None, help="Learning: max such resets.")
@click.option("--seed", type=SEED, default=0, show_default=True, help="Seed of learning and simulate.")
def query(scenario: Optional[Path], query_text: Optional[str], demo_name: Optional[str], queries: tuple[str, ...],
          query_file: Optional[Path], planning_problem: Optional[int], preset: Optional[str],
          horizon: Optional[int], period_steps: Optional[int], opponents: Optional[str], collision: Optional[str],
          backend: str, verifyta_exe: Optional[str], state_budget: int, time_limit: float, as_json: bool,
          learn: bool, good_runs: Optional[int], total_runs: Optional[int], runs_per_state: Optional[int],
          eval_runs: Optional[int], max_iterations: Optional[int], reset_no_better: Optional[int],
          max_reset_learning: Optional[int], seed: int, time_mode: str = "sampled") -> int:
    """Answer UPPAAL queries (E[], control: A[], A[] ... under S, maxE, simulate ...) on SCENARIO's game.

    Exit codes: 0 answered, 3 some query inconclusive (a limit stopped the engine), 2 bad input.
    """
    started = _command_started()  # the time limit counts from here
    from .engine.explore import Limits
    from .query import Model
    from .query.model import results_to_json_lines
    from .query.runner import build_game, collect_queries, exit_code, format_text, run_engine, run_verifyta_backend

    if demo_name is not None and scenario is not None and query_text is None:
        scenario, query_text = None, str(scenario)  # `query --demo-name X "QUERY"`
    if state_budget < 1:
        _fail(f"--state-budget must be at least 1 (got {state_budget})")
    if not 0 < time_limit < float("inf"):
        _fail(f"--time-limit must be a positive number of seconds (got {time_limit})")
    parsed = collect_queries(([query_text] if query_text is not None else []) + list(queries), query_file)
    game = build_game(scenario, demo_name, planning_problem, preset, horizon, period_steps, opponents,
                      collision=collision, time=time_mode)
    learning = {k: v for k, v in dict(good_runs=good_runs, total_runs=total_runs, runs_per_state=runs_per_state,
                                     eval_runs=eval_runs, max_iterations=max_iterations,
                                     reset_no_better=reset_no_better,
                                     max_reset_learning=max_reset_learning).items() if v is not None}
    if learning and not learn and backend == "engine":
        _fail("learning parameters (--good-runs, ...) need --learn (the engine's default for minE/maxE is the exact DP)")
    if backend == "verifyta":
        from .uppaal.verifyta import learning_args

        args = learning_args(**learning, seed=seed)
        results = run_verifyta_backend(game, parsed, executable=verifyta_exe, timeout=time_limit, args=args)
    else:
        options = None
        if learn:
            from .engine.learn import LearningOptions

            options = LearningOptions(seed=seed, **learning).validate()
        model = Model(game, Limits(max_states=state_budget, time_limit=time_limit, deadline=started + time_limit),
                      seed=seed, learning=options)
        results = run_engine(model, parsed)
    click.echo(results_to_json_lines(results) if as_json else format_text(results))
    return exit_code(results)


@cli.command()
@click.argument("scenario", required=False, type=click.Path(path_type=Path))
@click.option("--demo-name", default=None, help="Use a demo scenario (overtake, tjunction, crossing) instead of SCENARIO.")
@click.option("--out", "out", required=True, type=click.Path(path_type=Path),
              help="The UPPAAL model to write (model.xml); its queries go next to it (model.q).")
@click.option("--planning-problem", "planning_problem", type=int, default=None, help="Planning problem id.")
@click.option("--preset", default="paper", show_default=True, help="Game preset to export.")
@click.option("--horizon", type=int, default=None, help="Number of periods (the model's MAXT).")
@click.option("--period", "--period-steps", "period_steps", type=int, default=None,
              help="Period in scenario time steps.")
@click.option("--opponents", type=click.Choice(["replay", "nondeterministic"]), default=None)
@click.option("--collision", type=click.Choice(["exact", "circles", "centre-distance"]), default=None,
              help="Collision test: exact (separating axes), circles (circle cover), centre-distance (the circle centres of both vehicles within a threshold); default: the preset's.")
@click.option("--time", "time_mode", type=click.Choice(["continuous", "sampled"]), default="sampled",
              show_default=True, help="continuous: the model checks the swept areas between time steps too.")
def convert(scenario: Optional[Path], demo_name: Optional[str], out: Path, planning_problem: Optional[int],
            preset: str, horizon: Optional[int], period_steps: Optional[int], opponents: Optional[str],
            collision: Optional[str], time_mode: str = "sampled") -> int:
    """Write SCENARIO's game as a UPPAAL 5 model (--out model.xml) and its queries (model.q)."""
    from .query.runner import build_game
    from .uppaal.export import export_uppaal

    if out.suffix.lower() != ".xml":
        _fail(f"--out must name an .xml file (got {out})")
    if out.is_dir():
        _fail(f"--out {out} is a directory; name the model file to write (model.xml)")
    if not out.parent.is_dir():
        _fail(f"--out directory {out.parent} does not exist")
    q_path = out.with_suffix(".q")
    if scenario is not None and Path(scenario).is_file():
        for target in (out, q_path):  # the same file by inode, links included
            if target.exists() and os.path.samefile(scenario, target):
                _fail(f"--out would write {target} over the input scenario {scenario}; choose another --out")
    game = build_game(scenario, demo_name, planning_problem, preset, horizon, period_steps, opponents,
                      collision=collision, time=time_mode)
    export_uppaal(game, out, q_path)
    click.echo(f"wrote {out} and {q_path}")
    return 0


@cli.command()
@click.argument("scenario", type=click.Path(path_type=Path))
@click.option("--out", "out", required=True, type=click.Path(path_type=Path),
              help="Directory for variant-K.xml, variant-K-solution.xml, variant-K.gif, critical.json, critical.md.")
@click.option("--planning-problem", "planning_problem", type=int, default=None,
              help="Planning problem id (default: the first in the file).")
@click.option("--count", type=int, default=3, show_default=True, help="Number of critical variants to write.")
@click.option("--opponents", type=int, default=2, show_default=True,
              help="How many of the nearest moving vehicles become adversaries.")
@click.option("--budget", type=int, default=400, show_default=True,
              help="Max behaviours to evaluate; a model of at most this many is searched exhaustively.")
@click.option("--time-limit", type=float, default=600.0, show_default=True, help="Max search time (s).")
@click.option("--horizon", type=int, default=3, show_default=True, help="Periods of the ego's room game (1-5).")
@click.option("--planner", "planner", default=None, metavar="MODULE:FUNCTION",
              help="A planner under test, plan(scenario, planning_problem) -> Trajectory, run on every variant "
                   "(e.g. commonupproad.critical.planners:reactive).")
@click.option("--no-gif", is_flag=True, help="Do not render variant-K.gif.")
@click.option("--json", "as_json", is_flag=True, help="Print critical.json to stdout.")
@click.option("--quiet", is_flag=True, help="No progress lines.")
def critical(scenario: Path, out: Path, planning_problem: Optional[int], count: int, opponents: int, budget: int,
             time_limit: float, horizon: int, planner: Optional[str], no_gif: bool, as_json: bool,
             quiet: bool) -> int:
    """Generate critical but avoidable variants of SCENARIO: the nearest vehicles brake or accelerate along
    their paths to leave the ego the least room, while a safe ego plan still exists.

    Exit codes: 0 at least --count variants written, 1 fewer, 3 the search stopped (at its budget, its time
    limit or by an interrupt) with fewer, 2 bad input.
    """
    from .critical import CriticalOptions, RoomGame, run_critical

    options = CriticalOptions(count=count, opponents=opponents, budget=budget, time_limit=time_limit,
                              room=RoomGame(horizon=horizon), gif=not no_gif)
    echo = None if (quiet or as_json) else (lambda m: click.echo(m, err=True))
    report = run_critical(scenario, out, planning_problem, options, planner=planner, echo=echo)
    if as_json:
        click.echo(json.dumps(report, indent=2, default=str))
    else:
        for v in report["variants"]:
            put = v.get("planner_under_test")
            click.echo(f"{v['name']}: room {v['room']['room']} (original {report['original']['room']['room']}),"
                       f" {v['behaviour']}" + ("" if put is None else f"; planner under test "
                                                                      f"{'valid' if put['valid'] else 'fails'}"))
        for n in report["notes"]:
            click.echo(f"note: {n}")
        click.echo(f"wrote {out / 'critical.json'} and {out / 'critical.md'}")
    if len(report["variants"]) >= count:
        return 0
    if report.get("search", {}).get("stopped_by") == "interrupted":
        click.echo("interrupted: inconclusive", err=True)
        return 3
    return 3 if report.get("search", {}).get("stopped_by") else 1


@cli.group()
def uppaal() -> None:
    """UPPAAL models: syntax and type checking, verification."""


@uppaal.command("check")
@click.argument("model", type=click.Path(path_type=Path))
def uppaal_check(model: Path) -> int:
    """Check a UPPAAL 5 XML model: exit 0 valid, 1 invalid (one line per error), 2 unreadable."""
    from .query.runner import check_model_file

    code, lines = check_model_file(model)
    for line in lines:
        click.echo(line)
    return code


@uppaal.command("verify")
@click.argument("model", type=click.Path(path_type=Path))
@click.argument("queries", required=False, type=click.Path(path_type=Path))
@click.option("-q", "--query", "texts", multiple=True, help="A query (repeatable), after those of QUERIES.")
@click.option("--json", "as_json", is_flag=True, help="One JSON object per query (the keys of query --json).")
@click.option("--state-budget", type=int, default=5_000_000, show_default=True, help="Max states to store.")
@click.option("--time-limit", type=float, default=None,
              help="Max time (s) of building the network, exploring and every query, counted from the command's start.")
@click.option("--seed", type=SEED, default=0, show_default=True, help="Seed of simulate's random runs.")
@click.option("--kernels", type=click.Choice(["auto", "now", "off"]), default="auto", show_default=True,
              help="The model's stateless functions as numba kernels: once their Python has cost 1 CPU second "
                   "(auto; at once where this machine caches their machine code), from the first call (now: "
                   "compiled on the first run, cached for later ones), or never (off).")
def uppaal_verify(model: Path, queries: Optional[Path], texts: tuple, as_json: bool, state_budget: int,
                  time_limit: Optional[float], seed: int = 0, kernels: str = "auto") -> int:
    """Verify a UPPAAL 5 timed-game network without UPPAAL (digitised time): E<> E[] A[] A<> A[ U ],
    control: A[] / A<> / A[ U ], strategy S = ..., ... under S, minE/maxE, simulate [<=T; N] {...}.
    Without QUERIES or -q, the model's own."""
    started = _command_started()
    from .uppaal.verify.verifier import run_command

    code, out, err = run_command(model, queries, texts, as_json, state_budget, time_limit, started, seed=seed,
                                 kernels=kernels)
    click.echo(out)
    for line in err:
        click.echo(line, err=True)
    return code


def _inputs(dynamics: str, acc, yaw, steer, current) -> Optional[tuple[tuple[float, float], ...]]:
    """The action grid from --accelerations / --yaw-rates / --steering-rates, or None to keep the preset's."""
    if acc is None and yaw is None and steer is None:
        return None
    first = {a for a, _ in current}
    second = {b for _, b in current}
    if dynamics == "ks":
        if yaw is not None:
            _fail("--yaw-rates applies to unicycle models; use --steering-rates with the KS model")
        steer = steer if steer is not None else tuple(sorted(first))
        acc = acc if acc is not None else tuple(sorted(second))
        return tuple((s, a) for s in steer for a in acc)
    if dynamics == "pm":
        if yaw is not None or steer is not None:
            _fail("the point-mass model takes --accelerations only")
        return tuple((ax, ay) for ax in acc for ay in acc)
    if steer is not None:
        _fail("--steering-rates applies to the KS model; use --yaw-rates with unicycle models")
    acc = acc if acc is not None else tuple(sorted(first))
    yaw = yaw if yaw is not None else tuple(sorted(second))
    return tuple((a, w) for a in acc for w in yaw)


def main(argv: Optional[list[str]] = None) -> None:
    """Console entry point: maps every error to one line on stderr and an exit code.

    As the process's own entry point (``argv`` None), the objects alive at exit are frozen out of the garbage
    collector (``gc.freeze`` at exit): the interpreter's shutdown then skips collecting them, which saves
    about a second after a large run -- time the user waits for."""
    from . import _signals
    from .outputs import abort_all

    if argv is None:
        import atexit
        import gc

        atexit.register(gc.freeze)
    saved = _signals.install_command_handlers()
    try:
        _main(argv)
    except BaseException:
        _signals.ignore_signals()
        abort_all()  # an interrupted or failed run leaves the output folder as it was
        raise
    finally:
        if argv is None:  # the process ends here: a signal during the interpreter's own shutdown (when
            _signals.ignore_signals()  # it has reset the handlers) would otherwise kill it with no word
        else:
            _signals.restore(saved)


def _interrupted(exc: Optional[BaseException] = None) -> None:
    from . import _signals
    from .outputs import abort_all

    _signals.ignore_signals()
    abort_all()
    detail = ""
    seen = 0
    while exc is not None and seen < 10:  # click wraps the interrupt in Abort; the plan's summary is its cause
        if type(exc).__name__ == "OutputsInterrupted":
            detail = str(exc)
            break
        exc, seen = exc.__cause__ or exc.__context__, seen + 1
    click.echo(f"interrupted: inconclusive ({detail})" if detail else "interrupted: inconclusive", err=True)
    sys.exit(3)


def _main(argv: Optional[list[str]] = None) -> None:
    warnings.filterwarnings("ignore")
    args = sys.argv[1:] if argv is None else argv
    debug = "--debug" in args
    try:
        if os.environ.get("_COMMONUPPROAD_COMPLETE"):  # shell completion: click's own entry point
            rv = cli.main(args=args, prog_name="commonupproad", standalone_mode=False)
        else:  # not through cli.main, which echoes an empty line to stderr on Ctrl-C before its Abort
            with cli.make_context("commonupproad", list(args)) as ctx:
                rv = cli.invoke(ctx)
    except click.exceptions.Exit as exc:
        sys.exit(exc.exit_code)
    except click.ClickException as exc:
        click.echo(f"error: {exc.format_message()}", err=True)
        sys.exit(EXIT_BAD_INPUT)
    except (click.exceptions.Abort, KeyboardInterrupt) as exc:
        _interrupted(exc)
    except InputError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(EXIT_BAD_INPUT)
    except Exception as exc:  # a bug: still one line unless --debug
        from ._signals import is_interrupt

        if is_interrupt(exc):  # an interrupt a C extension reported as its own error
            _interrupted(exc)
        if debug:
            traceback.print_exc()
        click.echo(f"internal error: {type(exc).__name__}: {exc} (rerun with --debug for a traceback)", err=True)
        sys.exit(EXIT_INTERNAL)
    sys.exit(rv if isinstance(rv, int) else 0)


if __name__ == "__main__":  # pragma: no cover
    main()
