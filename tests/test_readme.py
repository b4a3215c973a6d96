"""The README's Python section runs as printed and writes its files into one folder."""
import re
import subprocess
import sys
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def python_section() -> str:
    text = README.read_text(encoding="utf-8")
    section = text[text.index("### Python"):]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


@pytest.mark.slow
def test_readme_python_section_runs(tmp_path):
    result = subprocess.run([sys.executable, "-c", python_section()], cwd=tmp_path, capture_output=True, text=True,
                            timeout=900)
    assert result.returncode == 0, result.stderr[-2000:]
    lines = dict(line.rsplit(": ", 1) for line in result.stdout.splitlines() if ": " in line)
    assert lines["control: A[] safe"].startswith("satisfied")
    assert lines["control: A<> goal under safe"] == "satisfied"
    assert lines["A<> goal() under safe"] == "not satisfied"  # verification of a permissive strategy
    assert lines["control: A<> goal() under safe"] == "satisfied"
    assert lines["A<> goal() under fast"] == "satisfied"
    assert lines["UPPAAL model valid"] == "True"
    assert [p.name for p in tmp_path.iterdir()] == ["readme-out"]  # nothing outside its folder
    written = {p.name for p in (tmp_path / "readme-out").iterdir()}
    assert {"reach.json", "model.xml", "model.q", "plan"} <= written
    assert (tmp_path / "readme-out" / "plan" / "solution.xml").exists()


def test_readme_output_table_names_what_plan_writes():
    """Every file name of the output table is one that `plan` can write (planning.py's names)."""
    from commonupproad import planning

    text = README.read_text(encoding="utf-8")
    table = text[text.index("`plan --demo` writes"):text.index("## User guide")]
    names = set(re.findall(r"`([\w.-]+\.(?:xml|gif|mp4|png|json|npz|md|q))`", table))
    known = {v for k, v in vars(planning).items() if k.endswith("_FILE") and isinstance(v, str)}
    from commonupproad.outputs import MANIFEST

    known.add(MANIFEST)
    names = {n for n in names if not n.startswith("ZAM_CUR")}  # the demo scenarios, written by --demo
    assert names <= known, names - known
    assert {"strategy_safe.npz", "strategy_safe.json", "report.json"} <= names


@pytest.mark.slow
@pytest.mark.parametrize("demo, one_horizon", [("tjunction", True), ("crossing", False)])
def test_demos_write_what_the_output_table_says(tmp_path, demo, one_horizon):
    """The T-junction demo is solved in one horizon (heatmap, strategy table and tree); the crossing demo by the
    receding planner (no strategy files, model.xml of its first horizon)."""
    out = tmp_path / "out"
    done = subprocess.run([sys.executable, "-m", "commonupproad", "plan", "--demo-name", demo, "--out", str(out),
                           "--quiet", "--no-validate"], capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]
    written = {p.name for p in out.iterdir()}
    common = {"scenario_with_plan.xml", "solution.xml", "plan.gif", "overview.png", "profile.png", "model.xml",
              "model.q", "report.json", "report.md"}
    strategy = {"heatmap.png", "strategy_safe.npz", "strategy_safe.json"}
    assert common <= written, common - written
    assert (strategy <= written) if one_horizon else not (strategy & written), written
    assert {n for n in written - common - strategy if not n.startswith("ZAM_CUR")} == {".commonupproad-run.json"}
