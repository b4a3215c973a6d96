"""What the ``query``, ``convert`` and ``uppaal check`` commands do, without click.

* :func:`collect_queries`: the queries of a command line (positional, ``-q``, a ``.q`` file) as parsed
  ``Query`` objects (syntax errors raise ``QuerySyntaxError`` with line:column);
* :func:`build_game`: a scenario (or demo) and the game options of the command line;
* :func:`run_engine` / :func:`run_verifyta_backend`: answer them on the engine or with UPPAAL's verifyta
  on the exported model, as :class:`~commonupproad.query.model.QueryResult` objects;
* :func:`format_text`, :func:`exit_code`, :func:`check_model_file`.
"""
from __future__ import annotations

import re
import subprocess
import tempfile
from pathlib import Path
from typing import Optional, Sequence

from ..errors import InputError
from ..uppaal.lang import formula as A
from .model import Model, QueryResult
from ..uppaal.lang.query import parse_query, parse_query_file

EXIT_OK, EXIT_INVALID, EXIT_BAD_INPUT, EXIT_INCONCLUSIVE = 0, 1, 2, 3


def collect_queries(positional: Sequence[str], file: Optional[Path]) -> list[A.Query]:
    """Parse the command line's queries, then the file's (in that order); at least one is needed."""
    parsed = [parse_query(q) for q in positional if q is not None]
    if file is not None:
        from ..resources import read_text_file

        text = read_text_file(file, "query file")
        parsed += list(parse_query_file(text).queries)
    if not parsed:
        raise InputError("give at least one query (QUERY, --query or --queries FILE.q)")
    return parsed


def build_game(scenario: Optional[Path], demo_name: Optional[str], planning_problem: Optional[int],
               preset: Optional[str], horizon: Optional[int] = None, period_steps: Optional[int] = None,
               opponents: Optional[str] = None, default_preset: str = "default", collision: Optional[str] = None,
               time: Optional[str] = None):
    """The TimedGame of a scenario file (or a demo) with the command line's options."""
    from ..game.options import preset as make_preset
    from ..game.timed_game import TimedGame
    from ..scenario.demos import DEMOS
    from ..scenario.loader import load_task

    if (scenario is None) == (demo_name is None):
        raise InputError("give either SCENARIO or --demo-name")
    game_kw: dict = {}
    if demo_name is not None:
        if demo_name not in DEMOS:
            raise InputError(f"unknown demo {demo_name!r} (known: {', '.join(DEMOS)})")
        game_kw = dict(DEMOS[demo_name].game)
    demo_preset = game_kw.pop("preset", default_preset)
    if preset is not None and preset != demo_preset:
        game_kw = {}  # another preset: the demo's tuning does not apply
    if period_steps is not None and period_steps < 1:
        raise InputError(f"--period must be at least one time step (got {period_steps})")
    options = make_preset(preset or demo_preset, **game_kw).with_(
        horizon=horizon, period_steps=period_steps, opponents=opponents, collision=collision, time=time).validate()
    if demo_name is not None:
        scenario = DEMOS[demo_name].write(Path(tempfile.mkdtemp(prefix="commonupproad-")))
    task = load_task(scenario, planning_problem)
    return TimedGame(task, options)


def run_engine(model: Model, queries: Sequence[A.Query]) -> list[QueryResult]:
    return [model.run(q) for q in queries]


# -------------------------------------------------------------------- verifyta
_VERDICTS = {"satisfied": "satisfied", "not satisfied": "not satisfied"}


def run_verifyta_backend(game, queries: Sequence[A.Query], executable: Optional[str] = None,
                         timeout: Optional[float] = None, workdir: Optional[Path] = None,
                         args: tuple[str, ...] = ()) -> list[QueryResult]:
    """Export ``game`` (``uppaal.export``), run verifyta on it with ``queries`` and parse what it printed.

    Raises ``VerifytaNotFound`` (one line, an InputError) when verifyta is not installed; nothing is
    answered by the engine instead.
    """
    from ..uppaal.export import export_uppaal
    from ..uppaal.verifyta import VerifytaFailed, run_verifyta, verifyta_path

    exe = verifyta_path(executable)
    if exe is None:
        from ..uppaal.verifyta import VerifytaNotFound

        where = f" at {executable}" if executable else " (not on PATH, $UPPAAL_VERIFYTA unset)"
        raise VerifytaNotFound(f"verifyta was not found{where}; UPPAAL is proprietary: install it or use "
                               "--backend engine")
    directory = Path(workdir) if workdir is not None else Path(tempfile.mkdtemp(prefix="commonupproad-uppaal-"))
    xml, qfile = directory / "model.xml", directory / "queries.q"
    export_uppaal(game, xml, None)
    qfile.write_text("".join(" ".join(q.text.split()) + "\n" for q in queries), encoding="utf-8")
    try:
        run = run_verifyta(xml, qfile, args=tuple(args), executable=exe, timeout=timeout)
    except subprocess.TimeoutExpired:
        note = f"verifyta did not finish within {timeout:g} s (--time-limit)"
        return [QueryResult(q.text, "inconclusive", float(timeout or 0.0), 0, notes=(note,)) for q in queries]
    except VerifytaFailed as exc:
        raise InputError(f"verifyta failed: {exc}") from None
    except OSError as exc:
        raise InputError(f"cannot run verifyta {exe}: {exc.strerror or exc}") from None
    by_index = {f.index: f for f in run.formulas}
    results = []
    for i, q in enumerate(queries, start=1):
        f = by_index.get(i)
        if f is None:
            results.append(QueryResult(q.text, "inconclusive", 0.0, 0, notes=("verifyta printed no result",)))
            continue
        verdict = _VERDICTS.get(f.verdict or "", "inconclusive")
        notes = ["answered by verifyta", "compile_s is not measured for verifyta"]
        if f.verdict and verdict == "inconclusive":
            notes.append(f"verifyta: formula {f.verdict}")
        if f.result:
            notes.append(f"verifyta result: {f.result}")
        trace = {"verifyta": f.traces} if getattr(f, "traces", None) else None
        results.append(QueryResult(q.text, verdict, (f.cpu_ms or 0) / 1000.0, f.states_stored or f.states_explored
                                   or 0, 0.0, q.name, _value(f.result), tuple(notes), trace))
    return results


def _value(result: Optional[str]) -> Optional[float]:
    """The number of verifyta's ``-- Result:`` line for expectations (e.g. ``-64.2 +/- 1.3 (95% CI)``)."""
    if not result:
        return None
    m = re.match(r"\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)(?:\s|$)", result)
    return float(m.group(1)) if m else None


# ---------------------------------------------------------------------- output
def format_text(results: Sequence[QueryResult]) -> str:
    lines = []
    for r in results:
        extra = f", value {r.value:.6g}" if r.value is not None else ""
        stored = f", strategy {r.strategy}" if r.strategy else ""
        lines.append(f"{r.query}\n  -> {r.verdict} ({r.states} states, {r.time_s * 1000:.1f} ms, "
                     f"compile {r.compile_s * 1000:.1f} ms{extra}{stored})")
        lines += [f"     {n}" for n in r.notes]
        if r.trace is not None and "text" in r.trace:
            lines.append(r.trace["text"].rstrip("\n"))
    return "\n".join(lines)


def exit_code(results: Sequence[QueryResult]) -> int:
    """3 if any query is inconclusive, else 0 (a "not satisfied" verdict is an answer, not an error)."""
    return EXIT_INCONCLUSIVE if any(r.verdict == "inconclusive" for r in results) else EXIT_OK


# ----------------------------------------------------------------- uppaal check
def check_model_file(path: Path) -> tuple[int, list[str]]:
    """(exit code, output lines) of ``uppaal check``: 0 valid, 1 invalid, 2 unreadable or not XML."""
    from ..uppaal.lang import check_model

    path = Path(path)
    if not path.is_file():
        raise InputError(f"cannot read model {path}: {'not a file' if path.exists() else 'not found'}")
    res = check_model(path)
    doc = [d for d in res.errors if d.where == "XML document"]
    if doc:
        d = doc[0]
        pos = f":{d.line}:{d.column}" if d.line else ""
        raise InputError(f"{path}{pos}: {d.message}")
    if res.ok:
        return EXIT_OK, [f"{path}: ok ({len(res.warnings)} warning{'s' if len(res.warnings) != 1 else ''})"] + \
            [_diag_line(path, d) for d in res.warnings]
    return EXIT_INVALID, [_diag_line(path, d) for d in res.errors]


def _diag_line(path: Path, d) -> str:
    """``file:line:col: where: message`` with the position in the XML file when the checker knows it,
    else ``file: where:line:col: message`` (the position inside that element's text)."""
    msg = d.message.replace("\n", " ")
    line, col = getattr(d, "file_line", None), getattr(d, "file_column", None)
    if line:
        return f"{path}:{line}:{col or 1}: {d.severity}: {d.where}: {msg}"
    pos = f":{d.line}:{d.column}" if d.line else ""
    return f"{path}: {d.severity}: {d.where}{pos}: {msg}"
