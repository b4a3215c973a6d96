"""The end-to-end ``plan`` job: scenario -> planner -> safe plan -> CommonRoad files, GIF and report.

:func:`run_plan` is four phases, each its own function: :func:`load_inputs` (read and validate; nothing is
written before it succeeds), :func:`choose_planner` (a :class:`~.engine.planner.Planner`), ``planner.plan(task)``,
and :func:`write_outputs` + :func:`write_report`.
"""
from __future__ import annotations

import json
import os
import tempfile
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Optional

from . import __version__
from .engine.explore import Limits
from .engine.planner import PLANNERS, Planner, PlanResult, make_planner
from .engine.verdict import (EXIT_ASSUMED, EXIT_BAD_INPUT, EXIT_INCONCLUSIVE, EXIT_NO_PLAN,  # noqa: F401
                             EXIT_PLAN, Verdict)
from .errors import InputError
from .outputs import OutputTransaction
from .game.options import GameOptions, preset
from .commonroad.pictures import (FAN_FILE, GIF_FILE, HEATMAP_FILE, MP4_FILE, OVERVIEW_FILE,  # noqa: F401
                                  PROFILE_FILE, PictureJob, PictureProcess, draw_pictures)
from .progress import Progress, compile_notice
from .scenario.loader import read_scenario, task_from_commonroad
from .scenario.task import PlanningTask

SCENARIO_FILE = "scenario_with_plan.xml"
SOLUTION_FILE = "solution.xml"
REPORT_FILE = "report.json"
REPORT_MD_FILE = "report.md"
MODEL_FILE = "model.xml"
QUERY_FILE = "model.q"
FAN_RUNS = 8
#: plan.gif holds at most this many frames: a longer plan is shown every k-th time step (each frame k time steps
#: long, so it still plays in real time); drawing and encoding cost grows with the frames
MAX_GIF_FRAMES = 300
STRATEGY_FILE = "strategy_safe.json"
STRATEGY_TABLE_FILE = "strategy_safe.npz"
#: the permissive safe strategy is also written as a tree up to this many explored states
STRATEGY_MAX_STATES = 100_000


@dataclass(frozen=True)
class PlanReport:
    scenario: str
    scenario_id: str
    planning_problem_id: int
    verdict: str
    safe: bool
    goal_reached: bool
    goal_time_step: Optional[int]
    horizon: int
    period_s: float
    actions: tuple[str, ...]
    search: dict
    seconds: dict
    outputs: dict
    notes: tuple[str, ...] = field(default=())
    #: the planner that made the plan: "single" (one horizon) or "receding"
    engine: str = "single"
    queries: dict = field(default_factory=dict)
    #: the drivability checker's verdicts on the written solution
    validation: dict = field(default_factory=dict)
    version: str = __version__
    #: the receding-horizon planner's record: stages, committed steps, per-stage times and states
    receding: dict = field(default_factory=dict)
    #: the assumption a ``safe_under_assumption`` plan rests on (CommonRoad's checker does not share it)
    assumption: Optional[str] = None
    #: no_safe_plan: what defeats every action sequence (obstacle, time step) and what was tried
    explanation: dict = field(default_factory=dict)
    #: when collisions and the road are checked: "continuous" (also between time steps) or "sampled"
    time: str = "sampled"

    @property
    def exit_code(self) -> int:
        verdict = Verdict(self.verdict)
        if verdict.safe and not self.safe:  # safe, but no trajectory was written (e.g. a goal off the road)
            return EXIT_INCONCLUSIVE
        return verdict.exit_code

    def to_dict(self) -> dict:
        d = asdict(self)
        d["times"] = d["seconds"]  # the report's timings under their documented name
        return d

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2)

    def to_text(self) -> str:
        lines = [
            f"scenario   {self.scenario_id} (planning problem {self.planning_problem_id})",
            f"verdict    {self.verdict}",
            f"horizon    {self.horizon} periods of {self.period_s:g} s",
            f"time       {self.time}" + (" (swept areas between time steps checked too)" if self.time == "continuous"
                                         else " (only the time steps are checked)"),
        ]
        if self.assumption:
            lines.append(f"assumption {self.assumption}")
        if self.safe or self.assumption:
            goal = f"yes, at time step {self.goal_time_step}" if self.goal_reached else "no"
            lines.append(f"goal       {goal}")
            lines.append(f"actions    {' '.join(self.actions)}")
        s = self.search
        stop = f", stopped by {s['stopped_by']}" if s.get("stopped_by") else ""
        if self.engine == "receding":
            r = self.receding
            lines.append(f"receding   {len(r['stages'])} stages of {r['horizon']} periods, committing {r['commit']};"
                         f" {r['committed_steps']} time steps committed, {r['fallbacks']} fallbacks,"
                         f" {r['seconds']:.2f} s{stop}")
        else:
            secs = sum(s["seconds"].values())
            lines.append(f"engine     {s['states']} states, {s['transitions']} transitions, {secs:.2f} s,"
                         f" peak {s['peak_memory_mb']:.0f} MB{stop}")
            for q, v in self.queries.items():
                shown = f"{v:.1f}" if isinstance(v, float) else v
                lines.append(f"query      {q}: {shown}")
        e = self.explanation
        if e.get("summary"):
            lines.append(f"why        {e['summary']}")
        if self.validation:
            v = self.validation
            lines.append(f"validation {'valid' if v['valid'] else 'not valid'} by the CommonRoad drivability checker"
                         f" (road boundary: {v['road_boundary_method']})")
            for c in v["checks"]:
                lines.append(f"           {c['name']}: {c['verdict']}" + (f" ({c['detail']})" if c["detail"] else ""))
        for note in self.notes:
            lines.append(f"note       {note}")
        for name, path in self.outputs.items():
            lines.append(f"wrote      {name}: {path}")
        return "\n".join(lines)


def prepare_output_dir(out: str | Path) -> Path:
    """Create ``out`` and prove it is writable, or raise InputError."""
    out = Path(out)
    try:
        if out.exists() and not out.is_dir():
            raise InputError(f"--out {out} exists and is not a directory")
        out.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=out, prefix=".write-test-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise InputError(f"cannot write to --out {out}: {exc.strerror or exc}") from None
    return out


@dataclass(frozen=True, eq=False)
class PlanInputs:
    """The validated inputs of one plan job."""

    scenario_path: Path
    scenario: Any  # commonroad Scenario (as read, without an ego)
    problems: Any  # commonroad PlanningProblemSet
    task: PlanningTask
    options: GameOptions
    planner: str
    receding: Any  # engine.receding.RecedingOptions
    seconds: float  # reading and validating


def load_inputs(scenario_path: str | Path, planning_problem_id: Optional[int] = None,
                options: Optional[GameOptions] = None, planner: str = "auto", receding=None) -> PlanInputs:
    """Phase 1: read the scenario and validate every option (raises InputError; writes nothing)."""
    from .engine.receding import RecedingOptions

    if planner not in PLANNERS:
        raise InputError(f"unknown planner {planner!r} (known: {', '.join(PLANNERS)})")
    t_start = time.perf_counter()
    scenario, problems = read_scenario(scenario_path)
    task = task_from_commonroad(scenario, problems, Path(scenario_path), planning_problem_id)
    options = (options if isinstance(options, GameOptions) else preset("default")).validate()
    ropts = (receding if receding is not None else RecedingOptions()).validate()
    return PlanInputs(Path(scenario_path), scenario, problems, task, options, planner, ropts,
                      time.perf_counter() - t_start)


#: the states ``commonupproad plan`` explores at most (``--state-budget``), over every stage and retry
PLAN_STATE_BUDGET = 5_000_000
#: the seconds ``commonupproad plan`` plans for at most (``--time-limit``), counted from the command's start
PLAN_TIME_LIMIT = 300.0


def plan_options(options: Optional[GameOptions] = None, time: Optional[str] = None, *,
                 stage_horizon: Optional[int] = None, commit_steps: Optional[int] = None,
                 brake: Optional[float] = None, time_limit: float = PLAN_TIME_LIMIT,
                 rear_end: str = "strict"):
    """The game and receding-horizon options ``commonupproad plan`` plans with (the command line, the batch
    and the benchmarks call this): ``options`` (default: the ``default`` preset) with its time semantics
    (``time`` None: continuous where the model supports it, else sampled), and the receding planner's
    stage horizon, commitment, fail-safe deceleration, time limit and rear-end rule (None: their defaults).
    Returns (GameOptions, RecedingOptions), both validated (InputError otherwise)."""
    from .engine.receding import RecedingOptions
    from .game.options import continuous_unsupported

    options = (options if options is not None else preset("default")).validate()
    if time is None:  # continuous by default, where the model supports it
        time = "sampled" if continuous_unsupported(options) else "continuous"
    options = options.with_(time=time).validate()
    rdefault = RecedingOptions()
    receding = RecedingOptions(horizon=rdefault.horizon if stage_horizon is None else stage_horizon,
                               commit=rdefault.commit if commit_steps is None else commit_steps,
                               brake=brake, time_limit=time_limit, rear_end=rear_end).validate()
    return options, receding


def choose_planner(inputs: PlanInputs, limits: Optional[Limits] = None) -> Planner:
    """Phase 2: the planner for the job (``inputs.planner``), routing on the scenario already read."""
    scenario, problems = inputs.scenario, inputs.problems
    return make_planner(inputs.planner, inputs.options, limits or Limits(progress=False), inputs.receding,
                        route_source=lambda task: _route(scenario, problems, task))


def run_plan(
    scenario_path: str | Path,
    out: str | Path,
    planning_problem_id: Optional[int] = None,
    options: GameOptions | None = None,
    limits: Limits | None = None,
    gif: bool = True,
    validate: bool = True,
    plots: bool = True,
    planner: str = "auto",
    receding=None,
    progress: Optional[Progress] = None,
    overwrite: bool = False,
    mp4: bool = False,
    fan: bool = False,
    checker=None,
) -> PlanReport:
    """Plan on one CommonRoad scenario and write the results into ``out``.

    ``planner``: ``receding`` chains horizon-bounded safe strategies with fail-safe terminal states
    (:mod:`commonupproad.engine.receding`, options ``receding``: RecedingOptions); ``single`` solves one
    horizon exhaustively; ``auto`` (default) uses ``receding`` when the goal lies beyond one horizon.
    ``progress`` (:class:`commonupproad.progress.Progress`) times the phases and shows them; its
    ``seconds`` become the report's ``seconds``.
    ``mp4``: also plan.mp4 (the GIF's frames as H.264, where an encoder exists; with ``gif`` only).
    ``fan``: also fan.gif (sampled safe runs of the strategy as moving ghosts; with ``plots`` only).
    ``checker``: a :class:`~.commonroad.validation.PreparedValidation` made without a scenario before this call
    (the command line makes it when it starts, so the checker loads beside the imports); it reads the scenario
    file once that is known to be good, and is closed by this call.  Without it, one is made after loading.
    Every file is staged inside ``out`` and moved into place when the run ends
    (:class:`commonupproad.outputs.OutputTransaction`); a folder holding another run's files is refused
    unless ``overwrite``.
    """
    progress = progress if progress is not None else Progress("off")
    compile_notice(progress)
    t_start = time.perf_counter()
    prepared = checker if validate else None
    if checker is not None and not validate:
        checker.close()
    try:
        inputs = load_inputs(scenario_path, planning_problem_id, options, planner, receding)
        transaction = OutputTransaction(out, (inputs.scenario_path,), overwrite)  # all files appear at the end
        out = transaction.begin()  # only once the input is known to be good: the staging folder
    except BaseException:
        if prepared is not None:
            prepared.close()
        raise
    progress.add("load", inputs.seconds)
    # the drivability checker loads in a forked process while the plan is found
    if prepared is not None:
        prepared.load_scenario(inputs.scenario_path, inputs.scenario, inputs.problems)
    elif validate:
        prepared = prepare_validation(inputs)
    # the pictures' process imports the drawing code while the plan is found
    pictures = PictureProcess.open(inputs.scenario, inputs.problems, out) if gif or plots else None
    try:
        result = choose_planner(inputs, limits).plan(inputs.task)
        for phase, secs in result.seconds.items():
            progress.add(phase, secs)
        try:
            outputs, validation, notes = write_outputs(inputs, result, out, gif=gif, validate=validate,
                                                       plots=plots, progress=progress, prepared=prepared, mp4=mp4,
                                                       fan=fan, pictures=pictures)
        except KeyboardInterrupt as exc:  # the plan was found; its files were not all written: none appear
            raise OutputsInterrupted(_interrupted_summary(result, progress.seconds)) from exc
    finally:
        if prepared is not None:
            prepared.close()
        if pictures is not None:
            pictures.close()
    seconds = progress.seconds
    seconds["total"] = time.perf_counter() - t_start
    report = make_report(inputs, result, outputs, seconds, validation, notes)
    write_report(report, out, transaction)
    transaction.commit()
    return report


class OutputsInterrupted(KeyboardInterrupt):
    """An interrupt while a found plan's files were written: the run is inconclusive (none of its files
    appear) and the message says what the planner had found and how long each phase took."""


def _interrupted_summary(result: PlanResult, seconds: dict) -> str:
    stats = result.stats or {}
    parts = [f"the {result.planner} planner's verdict was {result.verdict} before its files were all written"]
    for key in ("states", "transitions"):
        if isinstance(stats.get(key), (int, float)):
            parts.append(f"{stats[key]} {key}")
    phases = ", ".join(f"{k} {v:.2f} s" for k, v in seconds.items() if isinstance(v, (int, float)))
    return "; ".join(parts) + (f"; {phases}" if phases else "")


def write_outputs(inputs: PlanInputs, result: PlanResult, out: Path, gif: bool = True, validate: bool = True,
                  plots: bool = True, progress: Optional[Progress] = None,
                  prepared=None, mp4: bool = False, fan: bool = False,
                  pictures: Optional[PictureProcess] = None) -> tuple[dict[str, str], dict, list[str]]:
    """Phase 4: the plan's files in ``out`` -- scenario with the ego, solution, the checker's validation, GIF,
    pictures (fan.gif only with ``fan``), the game model and strategy -- each phase timed by ``progress``.
    Returns (outputs, validation, notes).  ``prepared``: a :func:`prepare_validation` of ``inputs`` made
    before planning (else the checker is loaded here).  ``pictures``: a
    :class:`~.commonroad.pictures.PictureProcess` made before planning, which draws the GIF and the pictures
    while the other files are written and the checker runs (else they are drawn here)."""
    progress = progress if progress is not None else Progress("off")
    files: dict[str, str] = {}
    drawn: dict[str, str] = {}
    exported: dict[str, str] = {}
    validation: dict = {}
    traj = result.trajectory
    pending_pictures = pending = job = None
    ego_id = None
    if traj is not None:
        if gif or plots:
            job = picture_job(inputs, result, gif=gif, plots=plots, mp4=mp4, fan=fan)
            if pictures is not None:
                pending_pictures = pictures.start(job)
        t = time.perf_counter()
        ego_id = write_plan_files(inputs, traj, out, files)
        progress.add("write", time.perf_counter() - t)
        if validate:  # the checks run in forked processes while the pictures are drawn
            t_val = time.perf_counter()
            pending = start_validate_plan(inputs, traj, ego_id, prepared)
        if job is not None and pending_pictures is None:
            drawn, seconds = draw_pictures(inputs.scenario, inputs.problems, replace(job, ego_id=ego_id), out)
            _add_phases(progress, seconds)
    t = time.perf_counter()
    notes = export_game(result, out, exported)
    progress.add("export", time.perf_counter() - t)
    if pending_pictures is not None:
        drawn, seconds = pending_pictures.result(ego_id)
        _add_phases(progress, seconds)
    if pending is not None:
        validation = pending.result().to_dict()
        progress.add("validation", time.perf_counter() - t_val)
    return {**files, **drawn, **exported}, validation, notes


def _add_phases(progress: Progress, seconds: dict) -> None:
    for phase in ("gif", "plots"):
        if phase in seconds:
            progress.add(phase, seconds[phase])


def picture_job(inputs: PlanInputs, result: PlanResult, gif: bool = True, plots: bool = True, mp4: bool = False,
                fan: bool = False) -> PictureJob:
    """The pictures of the plan ``result`` (with a trajectory): plan.gif (``gif``; plan.mp4 with ``mp4``);
    overview.png and profile.png (``plots``), and for synthesis the safe strategy's heatmap and a fan of its
    runs in the overview (fan.gif with ``fan``)."""
    traj, syn, task = result.trajectory, result.synthesis, inputs.task
    heatmap = runs = None
    t_mid = 0
    if plots and syn is not None and syn.strategy is not None:
        from .commonroad.fan import fan_trajectories, sample_fan
        from .commonroad.pictures import heatmap_data

        runs = fan_trajectories(syn.graph.game, sample_fan(syn.graph.game, syn.graph, syn.strategy, FAN_RUNS))
        t_mid = max(1, len(syn.graph.succ) // 2)
        heatmap = dict(heatmap_data(syn.graph.game, syn.graph, syn.strategy, t_mid), strategy=syn.strategy.name)
    return PictureJob(traj=traj, vehicle_size=(task.ego.vehicle.length, task.ego.vehicle.width), dt=task.dt,
                      gif=gif, gif_every=gif_stride(len(traj.time_steps)), mp4=mp4 and gif, plots=plots,
                      heatmap=heatmap, heatmap_layer=t_mid, fan=runs, fan_gif=fan and runs is not None)


def write_plan_files(inputs: PlanInputs, traj, out: Path, outputs: dict) -> int:
    """scenario_with_plan.xml (the ego as a dynamic obstacle) and solution.xml; returns the ego's obstacle id."""
    from .commonroad.files import write_scenario_with_plan, write_solution

    ego_id = write_scenario_with_plan(inputs.scenario, inputs.problems, inputs.task, traj, out / SCENARIO_FILE)
    outputs["scenario"] = str(out / SCENARIO_FILE)
    write_solution(inputs.task, traj, out / SOLUTION_FILE)
    outputs["solution"] = str(out / SOLUTION_FILE)
    return ego_id


def prepare_validation(inputs: PlanInputs):
    """The drivability checker loading in a forked process (:class:`~.commonroad.validation.PreparedValidation`)
    for :func:`start_validate_plan`; made before the planner runs, from the scenario as read."""
    from .commonroad.validation import PreparedValidation

    try:
        return PreparedValidation(inputs.scenario, inputs.problems)
    except (OSError, AssertionError):  # no process to spare (limits, a daemonic caller): load it when needed
        return None


def start_validate_plan(inputs: PlanInputs, traj, ego_id: int, prepared=None):
    """Start the drivability checker's verdicts on the plan's solution (in forked processes; ``.result()``),
    against the scenario without the planned ego obstacle ``ego_id``; by ``prepared``
    (:func:`prepare_validation`) when given."""
    from .commonroad.files import make_solution
    from .commonroad.validation import start_validation

    solution = make_solution(inputs.task, traj)
    if prepared is not None:
        return prepared.start(solution, frozenset({ego_id}))
    return start_validation(inputs.scenario, inputs.problems, solution, exclude_ids=frozenset({ego_id}))


def gif_stride(steps: int) -> int:
    """Every how many time steps plan.gif shows a frame: 1 up to :data:`MAX_GIF_FRAMES` steps."""
    return max(1, -(-int(steps) // MAX_GIF_FRAMES))


def export_game(result: PlanResult, out: Path, outputs: dict) -> list[str]:
    """model.xml/model.q of the one-horizon game, and the single-horizon planner's permissive strategy; returns
    notes on what was not written."""
    notes: list[str] = []
    if result.game is not None:
        notes += _export_model(result.game, out, outputs)
        if result.planner == "receding" and "model" in outputs:
            notes.append(f"model.xml is the game of one horizon ({result.game.horizon} periods) from the initial "
                         "state with the plan's options; the receding stages' fail-safe terminal sets and braking "
                         "action are not part of it, and no strategy file is written for a chain of stages")
    if result.synthesis is not None and result.synthesis.strategy is not None:
        notes += _write_strategy(result.synthesis, out, outputs)
    return notes


def make_report(inputs: PlanInputs, result: PlanResult, outputs: dict, seconds: dict, validation: dict,
                notes=()) -> PlanReport:
    """The report of the job (not yet written)."""
    seconds = dict(seconds)
    seconds.setdefault("total", sum(v for v in seconds.values() if isinstance(v, (int, float))))
    traj = result.trajectory
    goal_ts = traj.goal_time_step if traj is not None else None
    return PlanReport(
        scenario=str(inputs.scenario_path),
        scenario_id=inputs.task.scenario_id,
        planning_problem_id=inputs.task.ego.planning_problem_id,
        verdict=Verdict(result.verdict),
        safe=result.safe,
        goal_reached=goal_ts is not None,
        goal_time_step=goal_ts,
        horizon=result.horizon,
        period_s=result.period,
        actions=result.actions,
        search=result.stats,
        seconds={k: round(v, 3) for k, v in seconds.items()},
        outputs=dict(outputs),
        notes=tuple(result.notes) + tuple(notes),
        engine=result.planner,
        queries=result.queries,
        validation=validation,
        receding=result.record,
        assumption=result.assumption,
        explanation=result.explanation,
        time=getattr(inputs.options, "time", "sampled"),
    )


def write_report(report: PlanReport, out: Path, transaction: Optional[OutputTransaction] = None) -> None:
    """report.json and report.md in ``out`` (the staging folder of ``transaction``: the report names the files'
    final paths)."""
    from .commonroad.report_md import write_report_md

    report.outputs["report"] = str(out / REPORT_FILE)
    report.outputs["report_md"] = str(out / REPORT_MD_FILE)
    if transaction is not None:
        final = transaction.final_paths(dict(report.outputs))
        report.outputs.clear()
        report.outputs.update(final)
    (out / REPORT_FILE).write_text(report.to_json() + "\n")
    images = {k: Path(v).name for k, v in report.outputs.items() if v.endswith((".png", ".gif"))}
    write_report_md(report, out / REPORT_MD_FILE, images)


def _route(scenario, problems, task):
    """The route of commonroad-route-planner for the task's planning problem, or None and a note why not."""
    from .scenario.route import plan_route

    try:
        return plan_route(scenario, problems.planning_problem_dict[task.ego.planning_problem_id], task), []
    except Exception as exc:  # noqa: BLE001 - the route is guidance only
        return None, [f"no route from commonroad-route-planner ({type(exc).__name__}: {exc}); "
                      "the planner uses the Euclidean distance to the goal"]


def _write_strategy(syn, out: Path, outputs: dict) -> list[str]:
    """The permissive safe strategy: always as an exact table (strategy_safe.npz: per layer the fixed-point
    states and their allowed actions), and as a set-valued decision tree (strategy_safe.json) when small."""
    import numpy as np

    s = syn.strategy
    tables = {f"states_{t}": layer for t, layer in enumerate(s.layers[: len(s.allowed)])}
    tables.update({f"allowed_{t}": mask for t, mask in enumerate(s.allowed)})
    np.savez_compressed(out / STRATEGY_TABLE_FILE, action_names=np.array(s.action_names),
                        state_labels=np.array(syn.graph.game.state_labels), **tables)
    outputs["strategy_table"] = str(out / STRATEGY_TABLE_FILE)
    if syn.stats.states > STRATEGY_MAX_STATES:
        return [f"strategy tree skipped: {syn.stats.states} states exceed {STRATEGY_MAX_STATES} (the table is written)"]
    from .strategy.permissive import PermissiveTree

    PermissiveTree.from_strategy(s, syn.graph.game).save(out / STRATEGY_FILE)
    outputs["strategy"] = str(out / STRATEGY_FILE)
    return []


def _export_model(game, out: Path, outputs: dict) -> list[str]:
    """model.xml and model.q (UPPAAL 5) when the game can be exported, else a note saying why not."""
    from .uppaal.export import export_uppaal

    try:
        export_uppaal(game, out / MODEL_FILE, out / QUERY_FILE)
    except InputError as exc:
        return [f"no UPPAAL model written: {exc}"]
    outputs["model"] = str(out / MODEL_FILE)
    outputs["queries"] = str(out / QUERY_FILE)
    return []
