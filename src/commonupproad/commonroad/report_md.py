"""A readable Markdown report of one ``plan`` job (from ``PlanReport.to_dict()``)."""
from __future__ import annotations

from pathlib import Path
from typing import Mapping, Optional


def _cell(value) -> str:
    text = "" if value is None else str(value)
    return text.replace("|", "\\|").replace("\n", " ")


def _fmt(value) -> str:
    if isinstance(value, float):
        return f"{value:.3f}" if abs(value) < 100 else f"{value:.1f}"
    return str(value)


def _table(header: tuple[str, ...], rows) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in rows]
    return lines


def render_report_md(report: Mapping, images: Optional[Mapping[str, str]] = None) -> str:
    """The Markdown text of ``report`` (a PlanReport dict) with ``images`` (name -> relative path)."""
    r = dict(report)
    images = dict(images or {})
    out: list[str] = [f"# Plan report: {r.get('scenario_id', '?')}", ""]
    out += ["## Scenario", "",
            f"- scenario id: `{r.get('scenario_id', '')}`",
            f"- file: `{r.get('scenario', '')}`",
            f"- planning problem: {r.get('planning_problem_id', '')}",
            f"- engine: {r.get('engine', '')} (commonupproad {r.get('version', '')})",
            f"- horizon: {r.get('horizon', '')} periods of {_fmt(r.get('period_s', ''))} s", ""]
    goal = (f"yes, at time step {r.get('goal_time_step')}" if r.get("goal_reached") else "no")
    out += ["## Verdict", "", f"**{r.get('verdict', '')}**", "",
            f"- safe plan: {'yes' if r.get('safe') else 'no'}", f"- goal reached: {goal}"]
    why = (r.get("explanation") or {}).get("summary")
    if why:
        out.append(f"- why: {why}")
    out.append("")
    queries = r.get("queries") or {}
    if queries:
        out += ["## Queries", ""] + _table(("query", "verdict"), [(f"`{q}`", _fmt(v)) for q, v in queries.items()])
        out.append("")
    s = r.get("search") or {}
    if s:
        out += ["## Engine statistics", ""]
        rows = []
        for key, label in (("states", "states"), ("transitions", "transitions"),
                           ("states_expanded", "states expanded"), ("states_memoised", "states memoised"),
                           ("peak_memory_mb", "peak memory (MB)"), ("stopped_by", "stopped by")):
            if key in s and (s[key] is not None or key != "stopped_by"):
                rows.append((label, _fmt(s[key])))
        if s.get("states_per_layer"):
            rows.append(("states per layer", " ".join(str(n) for n in s["states_per_layer"])))
        out += _table(("statistic", "value"), rows) + [""]
        secs = s.get("seconds")
        if isinstance(secs, dict) and secs:
            out += ["Time per phase:", ""] + _table(("phase", "seconds"), [(k, f"{v:.4f}") for k, v in secs.items()])
            out.append("")
        elif isinstance(secs, (int, float)):
            out += [f"Search time: {secs:.3f} s", ""]
    v = r.get("validation") or {}
    if v:
        out += ["## Validation", "",
                f"{'Valid' if v.get('valid') else 'Not valid'} by the CommonRoad drivability checker "
                f"(road boundary: {v.get('road_boundary_method', '?')}).", ""]
        out += _table(("check", "verdict", "detail"),
                      [(c.get("name", ""), c.get("verdict", ""), c.get("detail", "")) for c in v.get("checks", [])])
        out.append("")
    actions = r.get("actions") or ()
    out += ["## Actions", ""]
    if actions:
        period = r.get("period_s") or 0.0
        out += _table(("period", "start (s)", "action"),
                      [(i, f"{i * period:.2f}", f"`{a}`") for i, a in enumerate(actions)])
    else:
        out.append("(no plan)")
    out.append("")
    seconds = r.get("seconds") or {}
    if seconds:
        out += ["## Timings", ""] + _table(("phase", "seconds"), [(k, f"{float(t):.3f}") for k, t in seconds.items()])
        out.append("")
    notes = r.get("notes") or ()
    if notes:
        out += ["## Notes", ""] + [f"- {n}" for n in notes] + [""]
    outputs = r.get("outputs") or {}
    if outputs:
        out += ["## Outputs", ""] + [f"- {k}: `{p}`" for k, p in outputs.items()] + [""]
    if images:
        out += ["## Figures", ""]
        for name, rel in images.items():
            out += [f"### {name}", "", f"![{name}]({Path(rel).as_posix()})", ""]
    return "\n".join(out).rstrip() + "\n"


def write_report_md(report: Mapping, path: str | Path, images: Optional[Mapping[str, str]] = None) -> Path:
    """Write the Markdown report of ``report`` (``PlanReport.to_dict()`` or the PlanReport) to ``path``."""
    if hasattr(report, "to_dict"):
        report = report.to_dict()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(render_report_md(report, images))
    return path
