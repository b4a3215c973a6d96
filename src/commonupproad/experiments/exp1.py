"""Experiment I of the paper: ten scenarios, syntax check, ``E[]``, ``safe`` and ``reachSafe`` (Table 1).

Per scenario: the start near the goal (``start.goal_start``), the ``paper``-preset game with
MAXT = 10, its UPPAAL export checked by our UPPAAL checker, then the paper's queries on
``query.Model`` (verbatim from ``query_exp1.q`` where the engine supports them, else the paper's
own wording), each with verdict, time and states.  UPPAAL's verdicts, CPU times and states come
from ``result_exp1.log`` (``uppaal.verifyta.parse_output``).  With the paper's models at hand, the
paper's own model file is also run through our UPPAAL verifier (``uppaal.verify``) on the same query
file: verdict, stored states and CPU time per query, beside UPPAAL's log and our native game.
"""
from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable, Optional

from ..errors import InputError, NotFoundError
from ..engine.explore import Limits
from ..game.timed_game import TimedGame
from ..query import Model
from ..uppaal.lang.query import parse_query
from ..scenario import load_task
from .cache import ResultCache
from .start import RULE_VERSION, goal_start, paper_model_start

#: the paper's wording of its queries (exist), (safe) and (reachSafe) (Sections 4 and 5)
PAPER_QUERIES: dict[str, str] = {
    "exist": "E[] !collide() && !offroad()",
    "safe": "strategy safe = control: A[] !collide() && !offroad()",
    "reachSafe": "strategy reachSafe = maxE(reward)[<=MAXT]: <> goal() under safe",
}
LABELS = ("exist", "safe", "reachSafe")
MODEL_SUFFIX = "_generated_lanelet.xml"
QUERY_FILE = "query_exp1.q"


@dataclass(frozen=True)
class Exp1Settings:
    horizon: int = 10
    preset: str = "paper"  # Experiment I is deterministic (exhaustive search and exact DP): no seed
    max_states: int = 5_000_000
    time_limit: float = 300.0
    #: label -> query text as given (the .q file's verbatim lines or PAPER_QUERIES)
    queries: tuple[tuple[str, str], ...] = tuple(PAPER_QUERIES.items())
    #: run the paper's own generated model through our UPPAAL verifier (when the models are at hand)
    verify_models: bool = True

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class QueryRecord:
    label: str
    text: str  # what was asked (verbatim)
    ran: str  # what the engine answered (differs when the verbatim text is unsupported)
    verdict: str
    ms: float
    states: int
    value: Optional[float] = None
    note: str = ""


@dataclass(frozen=True)
class Exp1Row:
    scenario: str
    file: str
    start: dict
    paper_start: Optional[dict]
    syntax_ok: bool
    syntax_ms: float
    syntax_errors: tuple[str, ...]
    explore_ms: float
    states: int
    queries: tuple[QueryRecord, ...]
    goal_under: Optional[QueryRecord]  # A<> goal() under reachSafe (extra column)
    uppaal: Optional[dict] = None  # label -> {verdict, ms, states}
    #: the paper's model on our verifier: label -> {verdict, ms, states, value}, plus build_ms (or error)
    verifier: Optional[dict] = None
    cached: bool = False

    def query(self, label: str) -> QueryRecord:
        for q in self.queries:
            if q.label == label:
                return q
        raise NotFoundError(label)

    def to_dict(self) -> dict:
        d = asdict(self)
        d.pop("cached")
        return d

    @classmethod
    def from_dict(cls, d: dict, cached: bool = False) -> "Exp1Row":
        d = {k: v for k, v in d.items() if k not in ("version", "cache_key")}
        d["queries"] = tuple(QueryRecord(**q) for q in d["queries"])
        d["goal_under"] = QueryRecord(**d["goal_under"]) if d.get("goal_under") else None
        d["syntax_errors"] = tuple(d.get("syntax_errors", ()))
        return cls(**d, cached=cached)


# ------------------------------------------------------------------- inputs
def read_query_file(path: Path) -> tuple[tuple[str, str], ...]:
    """The first three non-empty lines of the paper's query file as (label, text)."""
    try:
        lines = [ln.strip() for ln in Path(path).read_text(encoding="utf-8").splitlines()]
    except OSError as exc:
        raise InputError(f"cannot read {path}: {exc.strerror or exc}") from None
    lines = [ln for ln in lines if ln and not ln.startswith("//")]
    if len(lines) < 3:
        raise InputError(f"{path}: expected the paper's three queries, found {len(lines)} lines")
    return tuple(zip(LABELS, lines[:3]))


def uppaal_results(log: Optional[Path]) -> dict[str, dict]:
    """scenario -> label -> {verdict, ms, states} from a verifyta log (formula i = LABELS[i-1])."""
    if log is None:
        return {}
    from ..uppaal.verifyta import parse_output

    try:
        text = Path(log).read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise InputError(f"cannot read the UPPAAL log {log}: {exc.strerror or exc}") from None
    runs = parse_output(text)
    if not runs:
        raise InputError(f"{log}: no verifyta results in the log")
    out: dict[str, dict] = {}
    for run in runs:
        per = {}
        for f in run.formulas:
            if 1 <= f.index <= len(LABELS):
                states = f.states_stored if f.states_stored is not None else f.states_explored
                per[LABELS[f.index - 1]] = {"verdict": f.verdict, "ms": f.cpu_ms, "states": states}
        out[run.scenario or f"run{len(out) + 1}"] = per
    return out


def scenario_files(directory: Path) -> list[Path]:
    d = Path(directory)
    if not d.is_dir():
        raise InputError(f"--scenarios {d} is not a directory")
    files = sorted(d.glob("*.xml"))
    if not files:
        raise InputError(f"no CommonRoad .xml files in {d}")
    return files


# --------------------------------------------------------------------- runs
def _seconds(result: Any) -> float:
    """A QueryResult's solving time, without compile time when the result reports it separately."""
    t = getattr(result, "time_s", None)
    return float(t if t is not None else result.seconds)


def _run_query(model: Model, label: str, text: str) -> QueryRecord:
    from ..query.model import UnsupportedQuery

    attempts = [(text, "")]
    if "MAXTIME" in text:  # the paper models' name for the horizon; the engine's is MAXT
        attempts.append((text.replace("MAXTIME", "MAXT"), "MAXTIME renamed MAXT (the engine's name of the horizon)"))
    if label in PAPER_QUERIES and PAPER_QUERIES[label] != text:
        attempts.append((PAPER_QUERIES[label], "ran the paper's wording of the query"))
    failures: list[str] = []
    for ran, why in attempts:
        try:
            res = model.query(ran)
        except (UnsupportedQuery, InputError) as exc:
            failures.append(str(exc).split(" (known:")[0])
            continue
        parts = [f"verbatim query unsupported by the engine ({failures[0]})"] if failures else []
        note = "; ".join(parts + ([why] if why else []))
        break
    else:
        raise InputError(f"the engine cannot answer {text!r}: {failures[-1]}")
    value = getattr(res, "value", None)
    return QueryRecord(label, text, ran, res.verdict, round(_seconds(res) * 1000, 3), int(res.states),
                       None if value is None else float(value), note)


def verify_paper_model(model: Path, query_file: Path, time_limit: float, max_states: int) -> dict:
    """The paper's generated model and query file on our UPPAAL verifier: label -> {verdict, ms (CPU),
    states, value} for the file's first three queries, and ``build_ms``; ``{"error": ...}`` when the
    model or a query is refused."""
    from ..uppaal.verify import Limits as VerifierLimits, Verifier, read_queries
    from ..uppaal.verify.network import UnsupportedModel

    c0 = time.process_time()
    try:
        qs = read_queries(query_file)[:len(LABELS)]
        v = Verifier(model, VerifierLimits(max_states=max_states, time_limit=time_limit))
        build = time.process_time() - c0
        results = v.run(qs)
    except (UnsupportedModel, InputError) as exc:
        return {"error": str(exc).splitlines()[0]}
    out: dict = {"build_ms": round(build * 1000, 3)}
    for label, vq, r in zip(LABELS, qs, results):
        cpu = v.cpu.get(vq.index, r.time_s)
        out[label] = {"verdict": r.verdict, "ms": round(cpu * 1000, 3), "states": int(r.states),
                      "value": None if r.value is None else float(r.value)}
    return out


def _strategy_name(text: str) -> str:
    return parse_query(text).name or "reachSafe"


def run_scenario(path: Path, settings: Exp1Settings, models_dir: Optional[Path] = None,
                 uppaal: Optional[dict] = None) -> Exp1Row:
    """Experiment I on one scenario (not cached; see ``run_exp1``)."""
    from ..uppaal.lang import check_model
    from ..uppaal.export import export_uppaal

    task = load_task(path)
    start = goal_start(task, settings.horizon)
    game = TimedGame.from_task(task, settings.preset, horizon=settings.horizon, initial=start.state)
    t = time.perf_counter()
    xml_text, _ = export_uppaal(game, None)
    check = check_model(xml_text)
    syntax_ms = (time.perf_counter() - t) * 1000
    model = Model(game, Limits(max_states=settings.max_states, time_limit=settings.time_limit))
    t = time.perf_counter()
    graph = model.graph
    explore_ms = (time.perf_counter() - t) * 1000
    records = tuple(_run_query(model, label, text) for label, text in settings.queries)
    name = _strategy_name(records[-1].ran)
    goal_under = _run_query(model, "goalUnder", f"A<> goal() under {name}") if name in model.strategies else None
    paper = verifier = None
    if models_dir is not None:
        m = Path(models_dir) / f"{Path(path).stem}{MODEL_SUFFIX}"
        if m.exists():
            paper = paper_model_start(m).to_dict()
            qfile = Path(models_dir) / QUERY_FILE
            if settings.verify_models and qfile.is_file():
                verifier = verify_paper_model(m, qfile, settings.time_limit, settings.max_states)
    errors = tuple(str(e) for e in list(getattr(check, "errors", ()))[:5])
    return Exp1Row(Path(path).stem, Path(path).name, start.to_dict(), paper, bool(check.ok), round(syntax_ms, 3),
                   errors, round(explore_ms, 3), int(graph.stats.states), records, goal_under,
                   (uppaal or {}).get(Path(path).stem), verifier)


def warm_up(path: Path, settings: Exp1Settings) -> float:
    """Compile (or load) every numba kernel the experiment uses on a 2-period game; returns seconds."""
    t = time.perf_counter()
    run_scenario(path, Exp1Settings(**{**settings.to_dict(), "horizon": 2, "verify_models": False,
                                       "queries": tuple(settings.queries)}))
    return time.perf_counter() - t


def run_exp1(files: list[Path], settings: Exp1Settings, cache: ResultCache, uppaal_log: Optional[Path] = None,
             progress: bool = True, echo: Callable[[str], None] = lambda s: None) -> tuple[list[Exp1Row], dict]:
    """Experiment I on ``files`` (cached per scenario); returns the rows (in the log's order) and metadata."""
    from tqdm import tqdm

    uppaal = uppaal_results(uppaal_log)
    models_dir = Path(uppaal_log).parent if uppaal_log is not None else None
    key = {"kind": "exp1", **settings.to_dict(), "paper_models": models_dir is not None, "start_rule": RULE_VERSION}
    rows: list[Exp1Row] = []
    compile_s = None
    for path in tqdm(files, desc="Experiment I", unit="scenario", disable=not progress):
        hit = cache.load("exp1", path, key)
        row = None
        if hit is not None:
            try:
                row = Exp1Row.from_dict(hit, cached=True)
                row = Exp1Row(**{**row.__dict__, "uppaal": uppaal.get(row.scenario)})
            except (KeyError, TypeError, ValueError, AttributeError):
                row = None  # a damaged cache entry is recomputed
        if row is None:
            if compile_s is None:
                compile_s = warm_up(path, settings)
            row = run_scenario(path, settings, models_dir, uppaal)
            cache.store("exp1", path, key, row.to_dict())
        rows.append(row)
    order = {name: i for i, name in enumerate(uppaal)}
    rows.sort(key=lambda r: (order.get(r.scenario, len(order)), r.scenario))
    meta = {"compile_s": None if compile_s is None else round(compile_s, 3), "settings": settings.to_dict(),
            "uppaal_log": str(uppaal_log) if uppaal_log else None,
            "paper_order": {name: i + 1 for i, name in enumerate(uppaal)}}
    return rows, meta


__all__ = ["Exp1Row", "Exp1Settings", "LABELS", "PAPER_QUERIES", "QUERY_FILE", "QueryRecord", "read_query_file",
           "run_exp1", "run_scenario", "scenario_files", "uppaal_results", "verify_paper_model", "warm_up"]
