"""The verifyta backend: find it, run it, and parse its text output.

UPPAAL is proprietary and is not installed here: ``run_verifyta`` raises
``VerifytaNotFound`` unless ``verifyta`` is on PATH (or given), and nothing
pretends it ran.  ``parse_output`` reads verifyta's real text output, e.g. the
paper's ``result_exp1.log`` (several runs, each introduced by ``SCENARIO:``).
"""
from __future__ import annotations

import re
import shutil
import subprocess
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

from ..errors import InputError


class VerifytaNotFound(InputError):
    """verifyta is not installed (UPPAAL is proprietary)."""


class VerifytaFailed(RuntimeError):
    pass


@dataclass(frozen=True)
class FormulaResult:
    index: int
    location: str  # e.g. "query_exp1.q:2"
    verdict: Optional[str]  # "satisfied", "not satisfied", "may be satisfied", "may not be satisfied", or None
    result: Optional[str] = None  # the "-- Result:" text, if any
    states_stored: Optional[int] = None
    states_explored: Optional[int] = None
    cpu_ms: Optional[int] = None
    virtual_kib: Optional[int] = None
    resident_kib: Optional[int] = None
    learning: dict = field(default_factory=dict)


@dataclass(frozen=True)
class VerifytaRun:
    scenario: Optional[str]
    options: tuple[str, ...]
    seed: Optional[int]
    formulas: tuple[FormulaResult, ...]


_VERDICT = re.compile(r"-- Formula (is|is NOT|may be|may not be) satisfied\.")
_STAT = re.compile(r"-- (States stored|States explored|CPU user time used|Virtual memory used|Resident memory "
                   r"used)\s*:\s*(\d+)")
_LEARN = re.compile(r"^\s*(Number of [^:]+):\s*(\d+)\s*$")


def parse_output(text: str) -> list[VerifytaRun]:
    """Every run in verifyta's text output, with its formulas' verdicts and statistics."""
    runs: list[VerifytaRun] = []
    scenario, options, seed, formulas = None, [], None, []
    current: Optional[dict] = None
    in_options = False

    def close_formula():
        nonlocal current
        if current is not None:
            formulas.append(FormulaResult(**current))
            current = None

    def close_run():
        nonlocal scenario, options, seed, formulas
        close_formula()
        if formulas or scenario is not None:
            runs.append(VerifytaRun(scenario, tuple(options), seed, tuple(formulas)))
        scenario, options, seed, formulas = None, [], None, []

    for raw in text.splitlines():
        line = raw.rstrip()
        if line.startswith("SCENARIO:"):
            close_run()
            scenario = line.split(":", 1)[1].strip()
            continue
        if line.startswith("Options for the verification"):
            in_options = True
            continue
        m = re.match(r"Verifying formula (\d+) at (\S+)", line)
        if m:
            in_options = False
            close_formula()
            current = {"index": int(m.group(1)), "location": m.group(2), "verdict": None, "learning": {}}
            continue
        if in_options and line.startswith("  "):
            options.append(line.strip())
            s = re.match(r"Seed is (\d+)", line.strip())
            if s:
                seed = int(s.group(1))
            continue
        if current is None:
            continue
        v = _VERDICT.search(line)
        if v:
            current["verdict"] = {"is": "satisfied", "is NOT": "not satisfied", "may be": "may be satisfied",
                                  "may not be": "may not be satisfied"}[v.group(1)]
            continue
        if "-- Result:" in line:
            current["result"] = line.split("-- Result:", 1)[1].strip()
            continue
        st = _STAT.search(line)
        if st:
            key = {"States stored": "states_stored", "States explored": "states_explored",
                   "CPU user time used": "cpu_ms", "Virtual memory used": "virtual_kib",
                   "Resident memory used": "resident_kib"}[st.group(1)]
            current[key] = int(st.group(2))
            continue
        lm = _LEARN.match(line)
        if lm:
            current["learning"][lm.group(1)] = int(lm.group(2))
    close_run()
    return runs


def verifyta_path(explicit: Optional[str] = None) -> Optional[str]:
    """The verifyta executable: ``explicit``, else the one on PATH, else None."""
    if explicit:
        return explicit if Path(explicit).exists() else None
    return shutil.which("verifyta")


def run_verifyta(model: str | Path, queries: str | Path, args: tuple[str, ...] = (), executable: Optional[str] = None,
                 timeout: Optional[float] = None) -> VerifytaRun:
    """Run verifyta on a model and a query file and parse what it printed."""
    exe = verifyta_path(executable)
    if exe is None:
        raise VerifytaNotFound("verifyta is not installed or not on PATH (UPPAAL is proprietary); "
                               "the embedded engine answers the queries instead")
    proc = subprocess.run([exe, *args, str(model), str(queries)], capture_output=True, text=True, timeout=timeout)
    if proc.returncode != 0:
        first = (proc.stderr or proc.stdout).strip().splitlines()
        raise VerifytaFailed(f"verifyta exited with {proc.returncode}: {first[0] if first else ''}")
    runs = parse_output(proc.stdout + "\n" + proc.stderr)
    if not runs:
        raise VerifytaFailed("verifyta printed no formula results")
    return runs[0]
