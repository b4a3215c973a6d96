"""The tasks of a batch: every planning problem of every scenario file, under every point of the settings grid.

A task is identified by a stable id built from the scenario file's resolved path, the planning problem
and the settings, so the same batch always has the same task ids (``--resume`` relies on it), whatever
executor runs it.
"""
from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
import xml.etree.ElementTree as ET
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Iterable, Optional, Sequence

from ..errors import InputError

ENGINES = ("synthesis",)  # the game engine of both planners
PLANNERS = ("auto", "single", "receding")
COLLISIONS = ("exact", "circles", "centre-distance")
OPPONENTS = ("replay", "nondeterministic")
TIMES = ("continuous", "sampled")
REAR_END = ("strict", "follower")


@dataclass(frozen=True)
class Settings:
    """One point of the settings grid: the options of ``commonupproad plan`` (None: the plan default)."""

    preset: str = "default"
    horizon: Optional[int] = None
    period_steps: Optional[int] = None
    margin: Optional[float] = None
    collision: Optional[str] = None
    opponents: Optional[str] = None
    #: continuous / sampled; None: continuous where the model supports it (as ``plan``)
    time: Optional[str] = None
    planner: str = "auto"
    engine: str = "synthesis"
    accelerations: Optional[tuple[float, ...]] = None
    steering_rates: Optional[tuple[float, ...]] = None
    yaw_rates: Optional[tuple[float, ...]] = None
    commit_steps: Optional[int] = None
    stage_horizon: Optional[int] = None
    brake: Optional[float] = None
    rear_end: str = "strict"
    state_budget: int = 5_000_000
    time_limit: float = 300.0
    validate: bool = True

    #: the settings that can be swept (given as lists on the command line)
    SWEEPABLE = ("preset", "horizon", "period_steps", "margin", "collision", "opponents", "time", "planner",
                 "engine", "accelerations", "steering_rates", "yaw_rates", "commit_steps", "stage_horizon", "brake",
                 "rear_end")

    def to_dict(self) -> dict:
        return asdict(self)

    def label(self) -> str:
        """A short human label: the settings that differ from the defaults."""
        default = Settings()
        parts = []
        for f in fields(self):
            v = getattr(self, f.name)
            if v != getattr(default, f.name):
                shown = ",".join(f"{x:g}" for x in v) if isinstance(v, tuple) else v
                parts.append(f"{f.name}={shown}")
        return " ".join(parts) or "defaults"


def settings_grid(base: Settings, sweeps: dict[str, Sequence]) -> list[Settings]:
    """Every combination of the swept values (in the order given), applied to ``base``."""
    names = [n for n in Settings.SWEEPABLE if sweeps.get(n)]
    unknown = set(sweeps) - set(Settings.SWEEPABLE)
    if unknown:
        raise InputError(f"cannot sweep {', '.join(sorted(unknown))}")
    grid = []
    for combo in itertools.product(*(list(sweeps[n]) for n in names)):
        s = replace(base, **dict(zip(names, combo)))
        if s not in grid:
            grid.append(s)
    return grid


def check_settings(s: Settings) -> None:
    """Validate one grid point at the boundary (InputError with one line)."""
    if s.engine not in ENGINES:
        raise InputError(f"unknown engine {s.engine!r} (known: {', '.join(ENGINES)})")
    if s.planner not in PLANNERS:
        raise InputError(f"unknown planner {s.planner!r} (known: {', '.join(PLANNERS)})")
    if s.collision is not None and s.collision not in COLLISIONS:
        raise InputError(f"unknown collision test {s.collision!r} (known: {', '.join(COLLISIONS)})")
    if s.time is not None and s.time not in TIMES:
        raise InputError(f"unknown --time {s.time!r} (known: {', '.join(TIMES)})")
    if s.rear_end not in REAR_END:
        raise InputError(f"unknown --rear-end {s.rear_end!r} (known: {', '.join(REAR_END)})")
    if s.opponents is not None and s.opponents not in OPPONENTS:
        raise InputError(f"unknown opponents {s.opponents!r} (known: {', '.join(OPPONENTS)})")
    for name in ("horizon", "period_steps", "commit_steps", "stage_horizon"):
        v = getattr(s, name)
        if v is not None and v < 1:
            raise InputError(f"--{name.replace('_', '-')} must be at least 1 (got {v})")
    for name in ("margin", "brake"):
        v = getattr(s, name)
        if v is not None and not (math.isfinite(v) and v >= 0):
            raise InputError(f"--{name} must be a finite number >= 0 (got {v})")
    if s.state_budget < 1:
        raise InputError(f"--state-budget must be at least 1 (got {s.state_budget})")
    if not (math.isfinite(s.time_limit) and s.time_limit > 0):
        raise InputError(f"--time-limit must be positive (got {s.time_limit})")
    for name in ("accelerations", "steering_rates", "yaw_rates"):
        v = getattr(s, name)
        if v is not None and not all(math.isfinite(x) for x in v):
            raise InputError(f"--{name.replace('_', '-')} takes finite numbers (got {v})")


@dataclass(frozen=True)
class BatchTask:
    """One planning problem of one scenario file under one grid point."""

    task_id: str
    index: int  # position in the batch (results are ordered by it)
    scenario: str  # the path as given (or found in a directory)
    planning_problem: Optional[int]  # None: the file's planning problems could not be listed
    settings: Settings

    def to_dict(self) -> dict:
        return {"task_id": self.task_id, "index": self.index, "scenario": self.scenario,
                "planning_problem": self.planning_problem, "settings": self.settings.to_dict()}


def scenario_files(inputs: Iterable[str | Path]) -> list[Path]:
    """The CommonRoad files named by ``inputs``: files as given, directories searched recursively for *.xml."""
    files: list[Path] = []
    for item in inputs:
        p = Path(item)
        if p.is_dir():
            found = sorted(q for q in p.rglob("*.xml") if q.is_file())
            if not found:
                raise InputError(f"no CommonRoad files (*.xml) in directory {p}")
            files.extend(found)
        elif p.is_file():
            files.append(p)
        else:
            raise InputError(f"scenario {p} does not exist")
    seen, unique = set(), []
    for f in files:
        key = f.resolve()
        if key not in seen:
            seen.add(key)
            unique.append(f)
    if not unique:
        raise InputError("give at least one scenario file or directory")
    return unique


def planning_problem_ids(path: Path) -> list[int]:
    """The planning problem ids of a CommonRoad file in file order (a quick XML read; commonroad-io reads
    the file later, in the worker).  Raises InputError when the file is not a CommonRoad XML file."""
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise InputError(f"{path}: not readable as XML ({exc})") from None
    if root.tag != "commonRoad":
        raise InputError(f"{path}: not a CommonRoad file (root element <{root.tag}>)")
    ids = []
    for pp in root.iter("planningProblem"):
        try:
            ids.append(int(pp.get("id")))
        except (TypeError, ValueError):
            raise InputError(f"{path}: a planning problem has no integer id") from None
    if not ids:
        raise InputError(f"{path}: the file has no planning problem")
    return ids


def task_id(scenario: Path, planning_problem: Optional[int], settings: Settings) -> str:
    """Readable and stable: the file's stem, the planning problem and a hash of (resolved path, settings)."""
    key = json.dumps([str(scenario.resolve()), planning_problem, settings.to_dict()], sort_keys=True)
    digest = hashlib.sha1(key.encode()).hexdigest()[:10]
    stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", scenario.stem)[:80]
    pp = "x" if planning_problem is None else str(planning_problem)
    return f"{stem}__pp{pp}__{digest}"


def make_tasks(inputs: Iterable[str | Path], grid: Sequence[Settings], first: bool = False,
               planning_problems: Optional[Sequence[int]] = None) -> tuple[list[BatchTask], list[str]]:
    """All tasks of a batch, and notes on files that could not be listed (they become failed tasks)."""
    tasks: list[BatchTask] = []
    notes: list[str] = []
    wanted = set(planning_problems or ())
    for path in scenario_files(inputs):
        try:
            ids: list[Optional[int]] = list(planning_problem_ids(path))
        except InputError as exc:
            notes.append(str(exc))
            ids = [None]  # still a task: it fails in the worker with the loader's own message
        if wanted and ids != [None]:
            ids = [i for i in ids if i in wanted]
            if not ids:
                notes.append(f"{path}: none of the planning problems {sorted(wanted)}")
                continue
        if first:
            ids = ids[:1]
        for pp in ids:
            for s in grid:
                tasks.append(BatchTask(task_id(path, pp, s), len(tasks), str(path), pp, s))
    if not tasks:
        raise InputError("no task to run: " + ("; ".join(notes) if notes else "no planning problem selected"))
    return tasks, notes
