"""The ``critical`` job: scenario -> critical but avoidable variants, their measures, GIFs and a ranking.

1. The ``opponents`` dynamic obstacles nearest to the ego at its initial time
   step that move along a path (a trajectory prediction, a rectangle, at least
   1 m of path) become the adversaries; every other obstacle replays.
2. :mod:`.search` minimises the ego's room (:mod:`.room`) over the behaviour
   model (:mod:`.behaviour`), exhaustively or by beam search within ``budget``.
3. The ranked avoidable behaviours are confirmed one by one: the variant is
   written, this project's receding planner plans on it, and CommonRoad's
   ``valid_solution`` must accept the plan (the variant is then *avoidable*,
   with a checked solution written beside it); the changed vehicles'
   trajectories must pass the drivability checker's ``trajectory_feasibility``
   for every vehicle model that accepts the recording.  Behaviours failing
   either are reported and the next is tried, until ``count`` variants exist.
4. Optionally a planner under test runs on the original and every variant;
   its trajectories are judged by ``valid_solution``.
"""
from __future__ import annotations

import json
import math
import os
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from .. import __version__
from ..errors import InputError
from ..scenario.loader import read_scenario, task_from_commonroad
from .behaviour import BehaviourBounds, Track, changed_scenario, drivability_feasibility, track_of
from .room import RoomGame, best_margin
from .search import Candidate, Searcher, SearchResult

JSON_FILE = "critical.json"
MD_FILE = "critical.md"


@dataclass(frozen=True)
class CriticalOptions:
    count: int = 3
    opponents: int = 2
    budget: int = 400
    time_limit: float = 600.0
    beam: int = 6
    bounds: BehaviourBounds = field(default_factory=BehaviourBounds)
    room: RoomGame = field(default_factory=RoomGame)
    gif: bool = True
    #: behaviours that may fail confirmation (no checked plan, or the feasibility check) before giving up
    attempts: int = 6
    planner_time_limit: float = 120.0
    check_time_limit: float = 180.0

    def validate(self) -> "CriticalOptions":
        if self.count < 1:
            raise InputError(f"--count must be at least 1 (got {self.count})")
        if self.opponents < 1:
            raise InputError(f"--opponents must be at least 1 (got {self.opponents})")
        if self.budget < 1:
            raise InputError(f"--budget must be at least 1 (got {self.budget})")
        if not 0 < self.time_limit < math.inf:
            raise InputError(f"--time-limit must be a positive number of seconds (got {self.time_limit})")
        if not 1 <= self.room.horizon <= 5:
            raise InputError(f"--horizon must be in 1..5 periods (got {self.room.horizon})")
        self.bounds.validate()
        return self


def pick_tracks(scenario, task, n: int) -> dict[int, Track]:
    """The ``n`` moving vehicles nearest to the ego at its initial time step."""
    t0 = task.ego.initial_state.time_step
    ego = np.asarray(task.ego.initial_state.position)
    found = []
    for obs in scenario.dynamic_obstacles:
        tr = track_of(obs, float(scenario.dt))
        if tr is None or tr.path_length < 1.0 or not (tr.time_steps[0] <= t0 < tr.time_steps[-1]):
            continue
        k = int(t0 - tr.time_steps[0])
        found.append((float(np.hypot(*(tr.xy[k] - ego))), tr))
    found.sort(key=lambda f: f[0])
    return {tr.obstacle_id: tr for _, tr in found[:n]}


def _write_atomic(path: Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    with os.fdopen(fd, "w") as f:
        f.write(text)
    os.replace(tmp, path)


def _write_scenario(scenario, problems, path: Path) -> None:
    from commonroad.common.file_writer import CommonRoadFileWriter, OverwriteExistingFile

    from .._quiet import quiet_commonroad

    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=".xml")
    os.close(fd)
    with quiet_commonroad():
        CommonRoadFileWriter(scenario, problems, author="commonupproad", affiliation="commonupproad",
                             source="commonupproad critical", tags=sorted(scenario.tags or (), key=lambda tag: tag.value)
                             ).write_to_file(tmp, OverwriteExistingFile.ALWAYS)
    os.replace(tmp, path)


def _write_solution(solution, path: Path) -> None:
    from commonroad.common.solution import CommonRoadSolutionWriter

    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=".xml")
    os.close(fd)
    CommonRoadSolutionWriter(solution).write_to_file(str(Path(tmp).parent), Path(tmp).name, overwrite=True)
    os.replace(tmp, path)


def _states_of(trajectory) -> tuple[np.ndarray, np.ndarray]:
    ts = np.array([int(s.time_step) for s in trajectory.state_list])
    st = np.array([[s.position[0], s.position[1], s.orientation, s.velocity] for s in trajectory.state_list])
    return ts, st


class _Log:
    def __init__(self, echo: Optional[Callable[[str], None]]):
        self.echo = echo

    def __call__(self, msg: str) -> None:
        if self.echo is not None:
            self.echo(msg)


def run_critical(scenario_path: str | Path, out: str | Path, planning_problem_id: Optional[int] = None,
                 options: CriticalOptions = CriticalOptions(), planner: Optional[str] = None,
                 echo: Optional[Callable[[str], None]] = None) -> dict:
    """Generate critical variants of one scenario into ``out``; returns the critical.json content."""
    from ..planning import prepare_output_dir
    from .checker import run_planner, valid
    from .measures import trajectory_measures
    from .planners import load_planner, receding, solution_of

    options = options.validate()
    log = _Log(echo)
    t_start = time.perf_counter()
    scenario_path = Path(scenario_path)
    scenario, problems = read_scenario(scenario_path)
    task = task_from_commonroad(scenario, problems, scenario_path, planning_problem_id)
    pid = task.ego.planning_problem_id
    under_test = load_planner(planner) if planner else None
    tracks = pick_tracks(scenario, task, options.opponents)
    out = prepare_output_dir(out)
    if out.resolve() == scenario_path.resolve().parent and any(
            scenario_path.name == f"variant-{k}.xml" for k in range(1, options.count + 1)):
        raise InputError(f"--out {out} would overwrite the input {scenario_path.name}")
    report: dict = {"scenario": str(scenario_path), "scenario_id": task.scenario_id, "planning_problem_id": pid,
                    "version": __version__, "behaviour_model": options.bounds.to_dict(),
                    "room_game": {"horizon_periods": options.room.horizon,
                                  "period_s": options.room.game_options().period_steps * task.dt,
                                  "objective": "control: A[ safe U (goal or fail-safe terminal) ]"},
                    "adversaries": sorted(tracks), "variants": [], "unavoidable": [], "unconfirmed": [],
                    "notes": []}
    if not tracks:
        report["notes"].append("no moving vehicle with a trajectory prediction exists at the ego's initial time "
                               "step: nothing to change")
        return _finish(report, out, t_start)
    log(f"adversaries: {', '.join(str(i) for i in sorted(tracks))}")
    searcher = Searcher(task, tracks, options.bounds, options.room, options.budget, options.time_limit,
                        options.beam, progress=log)
    result = searcher.run()
    report["search"] = _search_dict(result)
    log(f"search: {result.method}, {result.evaluated} behaviours evaluated, {result.rejected} outside the bounds,"
        f" {result.seconds:.1f} s")
    if result.stopped_by == "interrupted":
        report["notes"].append(f"interrupted: inconclusive; {result.evaluated} behaviours were evaluated")
        return _finish(report, out, t_start)
    original = result.original()

    # the original: our plan, its measures, and the planner under test
    orig = {"room": original.room.to_dict()}
    orig["margin_m"] = best_margin(task, options.room) if original.room.avoidable else 0.0
    traj, why, secs = run_planner(receding, scenario_path, pid, options.planner_time_limit)
    if traj is not None:
        ok, why = valid(scenario_path, pid, solution_of(scenario, problems.planning_problem_dict[pid], traj),
                        options.check_time_limit)
        orig["solution_valid"] = ok
        ts, st = _states_of(traj)
        orig.update(trajectory_measures(task, ts, st))
        orig["crime"] = _crime(scenario, problems, traj, task)
    else:
        orig["solution_valid"] = False
    orig["solution_note"] = why
    if under_test is not None:
        orig["planner_under_test"] = _falsify(under_test, scenario_path, pid, scenario, problems, options)
    report["original"] = orig
    if not original.room.avoidable:
        report["notes"].append("the original scenario leaves the ego no safe strategy in the room game: no variant "
                               "can be more critical by the room")
    for c in result.unavoidable()[:10]:
        report["unavoidable"].append({"behaviour": c.label, "room": 0})
    # confirm the ranked behaviours
    k = 0
    ranked = [c for c in result.ranked() if c.room.room < original.room.room]
    # distinct criticality first: one behaviour per room profile (winning states per step), then the rest
    seen, first, rest = set(), [], []
    for c in ranked:
        (rest if c.room.winning in seen else first).append(c)
        seen.add(c.room.winning)
    for cand in first + rest:
        if k >= options.count or len(report["unconfirmed"]) >= options.attempts:
            break
        if cand.room.room >= original.room.room:
            break  # not more critical than the original
        name = f"variant-{k + 1}"
        entry = _confirm(cand, name, scenario, problems, scenario_path, task, pid, out, options, original,
                         under_test, log)
        if entry.get("confirmed"):
            report["variants"].append(entry)
            k += 1
        else:
            report["unconfirmed"].append(entry)
    if k < options.count:
        report["notes"].append(f"{k} of {options.count} variants confirmed (behaviours more critical than the "
                               "original that the model admits and the checks confirm)")
    return _finish(report, out, t_start)


def _confirm(cand: Candidate, name: str, scenario, problems, scenario_path: Path, task, pid: int, out: Path,
             options: CriticalOptions, original: Candidate, under_test, log) -> dict:
    from .checker import run_planner, valid
    from .measures import trajectory_measures
    from .planners import receding, solution_of

    entry = {"name": name, "behaviour": cand.label, "room": cand.room.to_dict(),
             "profiles": {str(p.obstacle_id): list(p.extra) for p in cand.profiles}}
    variant = changed_scenario(scenario, cand.tracks)
    tmp = out / f".{name}.candidate.xml"
    _write_scenario(variant, problems, tmp)
    log(f"{name}: {cand.label} (room {cand.room.room} vs {original.room.room}); planning on it")
    traj, why, secs = run_planner(receding, tmp, pid, options.planner_time_limit)
    if traj is None:
        tmp.unlink(missing_ok=True)
        entry["why"] = f"our planner found no solution: {why}"
        return entry
    solution = solution_of(variant, problems.planning_problem_dict[pid], traj)
    ok, why = valid(tmp, pid, solution, options.check_time_limit)
    if not ok:
        tmp.unlink(missing_ok=True)
        entry["why"] = f"our plan is not accepted by valid_solution: {why}"
        return entry
    # the drivability checker on every changed vehicle, for the models that accept its recording
    feas = {}
    for i, tr in cand.tracks.items():
        rec = _recorded_feasibility(scenario, i, task.dt)
        new = drivability_feasibility(tr, task.dt)
        applies = [m for m, v in rec.items() if v is True]
        feas[str(i)] = {"recorded": rec, "variant": new, "models_applied": applies,
                        "pass": all(new[m] is True for m in applies)}
    entry["feasibility"] = feas
    if not all(f["pass"] for f in feas.values()):
        entry["why"] = "a changed trajectory fails the drivability checker's feasibility for a model its recording passes"
        tmp.unlink(missing_ok=True)
        return entry
    path = out / f"{name}.xml"
    os.replace(tmp, path)
    sol_path = out / f"{name}-solution.xml"
    _write_solution(solution, sol_path)
    from ..scenario.loader import load_task

    vtask = load_task(path, pid)
    ts, st = _states_of(traj)
    entry.update(confirmed=True, file=str(path), solution=str(sol_path), solution_valid=True,
                 margin_m=best_margin(vtask, options.room), **trajectory_measures(vtask, ts, st))
    entry["crime"] = _crime(variant, problems, traj, task)
    if options.gif:
        entry["gif"] = str(_gif(variant, problems, task, traj, out / f"{name}.gif"))
    if under_test is not None:
        entry["planner_under_test"] = _falsify(under_test, path, pid, variant, problems, options)
    return entry


def _crime(scenario, problems, traj, task) -> dict:
    from .measures import crime_measures

    return crime_measures(scenario, problems, traj, task.ego.vehicle)


_RECORDED_FEASIBILITY: dict = {}


def _recorded_feasibility(scenario, obstacle_id: int, dt: float) -> dict:
    key = (str(scenario.scenario_id), obstacle_id)
    if key not in _RECORDED_FEASIBILITY:
        _RECORDED_FEASIBILITY[key] = drivability_feasibility(track_of(scenario.obstacle_by_id(obstacle_id), dt), dt)
    return _RECORDED_FEASIBILITY[key]


def _falsify(plan, path: Path, pid: int, scenario, problems, options: CriticalOptions) -> dict:
    from .checker import run_planner, valid
    from .planners import solution_of

    traj, why, secs = run_planner(plan, path, pid, options.planner_time_limit)
    if traj is None:
        return {"valid": False, "reason": why, "seconds": round(secs, 2)}
    try:
        solution = solution_of(scenario, problems.planning_problem_dict[pid], traj)
    except Exception as exc:  # noqa: BLE001 - the planner's output is judged, not trusted
        return {"valid": False, "reason": f"not a CommonRoad KS trajectory: {exc}", "seconds": round(secs, 2)}
    ok, why = valid(path, pid, solution, options.check_time_limit)
    return {"valid": ok, "reason": why, "seconds": round(secs, 2)}


def _gif(variant, problems, task, traj, path: Path) -> Path:
    """The variant with the checked solution drawn as the ego (commonroad.animation)."""
    from ..commonroad.animation import animate_plan

    ts, st = _states_of(traj)
    veh = task.ego.vehicle
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=".gif")
    os.close(fd)
    animate_plan(variant, problems, ts, tmp, None, st[:, :3], every=2, vehicle_size=(veh.length, veh.width))
    os.replace(tmp, path)
    return path


def _search_dict(r: SearchResult) -> dict:
    return {"method": r.method, "exhaustive": r.exhaustive, "behaviours_in_model": r.space,
            "evaluated": r.evaluated, "outside_bounds": r.rejected, "outside_bounds_by_kind": r.rejections,
            "avoidable": sum(c.room.avoidable for c in r.candidates),
            "unavoidable": len(r.unavoidable()), "stopped_by": r.stopped_by, "seconds": round(r.seconds, 2)}


def _finish(report: dict, out: Path, t_start: float) -> dict:
    report["seconds"] = round(time.perf_counter() - t_start, 2)
    fals = [v.get("planner_under_test") for v in report["variants"] if "planner_under_test" in v]
    if fals:
        put0 = report.get("original", {}).get("planner_under_test", {})
        report["falsification"] = {"variants": len(fals), "planner_valid": sum(f["valid"] for f in fals),
                                   "planner_valid_on_original": put0.get("valid"),
                                   "planner_fails_where_a_valid_solution_exists":
                                       [v["name"] for v in report["variants"]
                                        if not v.get("planner_under_test", {}).get("valid", True)]}
    _write_atomic(out / JSON_FILE, json.dumps(report, indent=2, default=_json_default) + "\n")
    _write_atomic(out / MD_FILE, ranking_md(report))
    return report


def _json_default(o):
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, float) and math.isinf(o):
        return None
    return str(o)


def ranking_md(report: dict) -> str:
    """critical.md: the variants ranked by room (least first), beside the original."""
    def ttc(v):
        x = v.get("ttc_min_s")
        return "-" if x is None else f"{x:.1f}"

    def crime(v, key):
        c = v.get("crime") or {}
        if not c.get("available"):
            return "n/a"
        x = c.get(key)
        return "-" if x is None else (f"{x:.2f}" if isinstance(x, float) else str(x))

    lines = [f"# Critical variants of {report['scenario_id']} (planning problem {report['planning_problem_id']})",
             ""]
    s = report.get("search", {})
    if s:
        how = "exhaustive over the behaviour model" if s["exhaustive"] else (
            f"{s['method']} search, not exhaustive" + (f" (stopped by {s['stopped_by']})" if s["stopped_by"] else ""))
        lines += [f"Adversaries: {', '.join(str(i) for i in report['adversaries'])}. Search: {how};"
                  f" {s['evaluated']} behaviours evaluated of {s['behaviours_in_model']},"
                  f" {s['outside_bounds']} outside the bounds, {s['unavoidable']} unavoidable"
                  f" (no safe ego strategy), {s['seconds']:.1f} s.", ""]
    lines += ["Room: winning states of the ego's stage game (fewer = more critical); safe actions at the start; "
              "margin of the best safe plan; TTC and clearance along the checked solution.", "",
              "| rank | scenario | behaviour (m/s² per segment) | room | safe actions at start | margin m | "
              "min TTC s | crime TTC s | crime TTR s | clearance m | planner under test |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    o = report.get("original")
    if o:
        put = o.get("planner_under_test")
        lines.append(f"| - | original | recorded | {o['room']['room']} | {o['room']['safe_actions_at_start']} | "
                     f"{o['margin_m']:g} | {ttc(o)} | {crime(o, 'ttc_min_s')} | {crime(o, 'ttr_start_s')} | "
                     f"{o.get('clearance_min_m', '-')} | "
                     f"{'-' if put is None else ('valid' if put['valid'] else 'fails')} |")
    for i, v in enumerate(report["variants"], 1):
        put = v.get("planner_under_test")
        gif = f" ([gif]({Path(v['gif']).name}))" if v.get("gif") else ""
        lines.append(f"| {i} | [{v['name']}]({Path(v['file']).name}){gif} | {v['behaviour']} | {v['room']['room']} | "
                     f"{v['room']['safe_actions_at_start']} | {v['margin_m']:g} | {ttc(v)} | {crime(v, 'ttc_min_s')} | "
                     f"{crime(v, 'ttr_start_s')} | {v['clearance_min_m']} |"
                     f" {'-' if put is None else ('valid' if put['valid'] else 'fails: ' + put['reason'][:60])} |")
    if report["unavoidable"]:
        lines += ["", f"Unavoidable behaviours (no safe ego strategy; not critical scenarios): "
                      f"{', '.join(u['behaviour'] for u in report['unavoidable'][:5])}"
                  + (" ..." if len(report["unavoidable"]) > 5 else "")]
    if report["unconfirmed"]:
        lines += ["", "Skipped behaviours:"] + [f"- {u['behaviour']}: {u.get('why', '')}" for u in report["unconfirmed"]]
    for n in report["notes"]:
        lines += ["", f"Note: {n}"]
    return "\n".join(lines) + "\n"
