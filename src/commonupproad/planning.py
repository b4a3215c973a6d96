"""The end-to-end ``plan`` job: scenario -> game -> safe plan -> CommonRoad files and GIF."""
from __future__ import annotations

import json
import os
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Optional

from . import __version__
from .engine.search import INCONCLUSIVE, NO_SAFE_PLAN, SearchLimits, SearchResult, plan_safe
from .errors import InputError
from .game.config import GameConfig
from .game.model import GameModel
from .scenario.loader import read_scenario, task_from_commonroad

SCENARIO_FILE = "scenario_with_plan.xml"
SOLUTION_FILE = "solution.xml"
GIF_FILE = "plan.gif"
REPORT_FILE = "report.json"

#: exit codes of ``commonupproad plan``
EXIT_PLAN, EXIT_NO_PLAN, EXIT_BAD_INPUT, EXIT_INCONCLUSIVE = 0, 1, 2, 3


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
    version: str = __version__

    @property
    def exit_code(self) -> int:
        if self.safe:
            return EXIT_PLAN
        return EXIT_NO_PLAN if self.verdict == NO_SAFE_PLAN else EXIT_INCONCLUSIVE

    def to_dict(self) -> dict:
        return asdict(self)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2)

    def to_text(self) -> str:
        lines = [
            f"scenario   {self.scenario_id} (planning problem {self.planning_problem_id})",
            f"verdict    {self.verdict}",
            f"horizon    {self.horizon} periods of {self.period_s:g} s",
        ]
        if self.safe:
            goal = f"yes, at time step {self.goal_time_step}" if self.goal_reached else "no"
            lines.append(f"goal       {goal}")
            lines.append(f"actions    {' '.join(self.actions)}")
        s = self.search
        stop = f", stopped by {s['stopped_by']}" if s.get("stopped_by") else ""
        lines.append(
            f"search     {s['states_expanded']} states expanded, {s['states_memoised']} memoised,"
            f" {s['seconds']:.2f} s{stop}"
        )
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


def run_plan(
    scenario_path: str | Path,
    out: str | Path,
    planning_problem_id: Optional[int] = None,
    config: GameConfig | None = None,
    limits: SearchLimits | None = None,
    gif: bool = True,
) -> PlanReport:
    """Plan on one CommonRoad scenario and write the results into ``out``."""
    config = (config or GameConfig()).validate()
    t_start = time.perf_counter()
    scenario, problems = read_scenario(scenario_path)
    task = task_from_commonroad(scenario, problems, Path(scenario_path), planning_problem_id)
    out = prepare_output_dir(out)  # only once the input is known to be good
    t_loaded = time.perf_counter()
    model = GameModel(task, config)
    result: SearchResult = plan_safe(model, limits)
    t_searched = time.perf_counter()
    outputs: dict[str, str] = {}
    seconds = {"load": t_loaded - t_start, "search": t_searched - t_loaded}
    goal_ts = None
    if result.plan is not None:
        from .commonroad.files import write_scenario_with_plan, write_solution
        from .commonroad.trajectory import plan_to_trajectory

        traj = plan_to_trajectory(model, result.plan)
        goal_ts = traj.goal_time_step
        ego_id = write_scenario_with_plan(scenario, problems, task, traj, out / SCENARIO_FILE)
        outputs["scenario"] = str(out / SCENARIO_FILE)
        write_solution(task, traj, out / SOLUTION_FILE)
        outputs["solution"] = str(out / SOLUTION_FILE)
        t_written = time.perf_counter()
        seconds["write"] = t_written - t_searched
        if gif:
            from .commonroad.animation import animate_plan

            animate_plan(scenario, problems, traj.time_steps, out / GIF_FILE, ego_id, traj.states)
            outputs["gif"] = str(out / GIF_FILE)
            seconds["gif"] = time.perf_counter() - t_written
    seconds["total"] = time.perf_counter() - t_start
    outputs["report"] = str(out / REPORT_FILE)
    report = PlanReport(
        scenario=str(scenario_path),
        scenario_id=task.scenario_id,
        planning_problem_id=task.ego.planning_problem_id,
        verdict=result.verdict,
        safe=result.plan is not None,
        goal_reached=result.plan is not None and result.plan.goal_step is not None,
        goal_time_step=goal_ts,
        horizon=model.horizon,
        period_s=model.period,
        actions=tuple(model.actions[k].name for k in result.plan.actions) if result.plan else (),
        search=result.stats.to_dict(),
        seconds={k: round(v, 3) for k, v in seconds.items()},
        outputs=outputs,
        notes=result.notes + _verdict_notes(result),
    )
    (out / REPORT_FILE).write_text(report.to_json() + "\n")
    return report


def _verdict_notes(result: SearchResult) -> tuple[str, ...]:
    if result.verdict == INCONCLUSIVE:
        return (f"inconclusive: stopped by {result.stats.stopped_by} before a safe plan was found",)
    if result.verdict == NO_SAFE_PLAN:
        return ("no action sequence stays on the road and collision-free for the whole horizon",)
    return ()
