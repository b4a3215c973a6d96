"""The UPPAAL export of paper-preset games: valid model, parseable queries, round-tripping const data."""
from __future__ import annotations

import re
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from commonupproad.errors import InputError
from commonupproad.game import GameModel
from commonupproad.query import parse_query, parse_query_file
from commonupproad.scenario.loader import load_task
from commonupproad.uppaal.lang import check_model
from commonupproad.uppaal.export import QUERIES, export_uppaal, obstacle_table

from pathlib import Path

#: the shared corpus next to the repository (as tests/conftest.py); optional
SHARED = Path(__file__).resolve().parents[2].parent / "shared"
PAPER_DIR = SHARED / "scenarios" / "paper"
PAPER_FILES = sorted(PAPER_DIR.glob("*.xml"))[:3] if PAPER_DIR.is_dir() else []
FUNCTIONS = ("collide", "offroad", "goal", "step", "can_act", "dist_goal")


def _ints(decl: str, name: str) -> np.ndarray:
    m = re.search(r"const int32_t " + re.escape(name) + r"\[[^=]*=\s*(\{.*?\});", decl, flags=re.S)
    assert m, f"{name} not declared"
    return np.array([int(v) for v in re.findall(r"-?\d+", m.group(1))], dtype=np.int64)


def _doubles(decl: str, name: str) -> np.ndarray:
    m = re.search(r"const double " + re.escape(name) + r"\[[^=]*=\s*(\{.*?\});", decl, flags=re.S)
    assert m, f"{name} not declared as double"
    return np.array([float(v) for v in re.findall(r"-?\d+(?:\.\d*)?(?:e[-+]?\d+)?", m.group(1))])


def _const(decl: str, name: str) -> int:
    m = re.search(r"const int(?:32_t)? " + re.escape(name) + r" = (-?\d+);", decl)
    assert m, f"{name} not declared"
    return int(m.group(1))


def _export_and_check(game, tmp_path):
    xml_path, q_path = tmp_path / "model.xml", tmp_path / "model.q"
    xml_text, q_text = export_uppaal(game, xml_path, q_path)
    assert xml_path.read_text() == xml_text and q_path.read_text() == q_text
    result = check_model(xml_text)
    assert result.ok, "\n".join(str(e) for e in result.errors)
    # well-formed, with the paper's DOCTYPE, and the query-relevant functions declared
    assert "<!DOCTYPE nta PUBLIC '-//Uppaal Team//DTD Flat System 1.6//EN'" in xml_text
    root = ET.fromstring(xml_text.split("\n", 2)[2])
    assert root.tag == "nta"
    decl = root.find("declaration").text
    for fn in FUNCTIONS:
        assert re.search(r"\b(bool|void|double|int32_t)\s+" + fn + r"\(", decl), fn
    assert {t.find("name").text for t in root.findall("template")} == {"Decisions", "Controller", "Dynamics"}
    controllable = [t for t in root.iter("transition") if t.get("controllable") == "true"]
    assert len(controllable) == 3
    assert [f.text for f in root.iter("formula")] == list(QUERIES)
    # queries
    qf = parse_query_file(q_text)
    assert [q.text for q in qf.queries] == list(QUERIES)
    for q in QUERIES:
        parse_query(q)
    # const data round-trips
    segs = np.asarray(game.predicates.road.segments) * 100.0
    assert _const(decl, "NSEG") == len(segs)
    np.testing.assert_array_equal(_doubles(decl, "SEG").reshape(-1, 4), segs)  # exact: repr round-trips
    nt, maxo = _const(decl, "NT"), _const(decl, "MAXO")
    assert nt == game.horizon * game.k + 1
    obs = _ints(decl, "OBS").reshape(nt, maxo, 5)
    np.testing.assert_array_equal(obs, obstacle_table(game))
    for i in range(nt):
        expected = game.predicates._paper_rects[game.t0 + i]
        present = obs[i][obs[i][:, 3] != -1]
        np.testing.assert_array_equal(present, expected.reshape(-1, 5))
    q0 = game.initial_state()
    assert [_const(decl, n) for n in ("X0", "Y0", "TH0", "V0")] == [int(v) for v in q0[:4]]
    assert _const(decl, "T0") == game.t0 and _const(decl, "MAXT") == game.horizon
    assert _const(decl, "WINDOW") == 20 and _const(decl, "THETA0") == game.dynamics.heading0_int
    assert _ints(decl, "GOAL_T").reshape(-1, 2).tolist() == [
        [int(np.ceil(g.time_step.start)), int(np.floor(g.time_step.end))] for g in game.task.goal.states]
    return xml_text


@pytest.mark.parametrize("name", ["overtake", "tjunction"])
def test_export_demo(demo_dir, name, tmp_path):
    game = GameModel.from_task(load_task(demo_dir[name]), "paper")
    _export_and_check(game, tmp_path)


@pytest.mark.parametrize("path", PAPER_FILES or [pytest.param(None, marks=pytest.mark.skip(
    reason=f"no paper scenarios under {PAPER_DIR}"))], ids=[p.name for p in PAPER_FILES] or ["no-shared"])
def test_export_paper(path, tmp_path):
    game = GameModel.from_task(load_task(path), "paper")
    _export_and_check(game, tmp_path)


def test_other_presets_export_the_general_model(demo_dir):
    """Non-paper presets go through the general export (tests/uppaal/test_export_general.py); PM raises."""
    task = load_task(demo_dir["overtake"])
    xml_text, _ = export_uppaal(GameModel.from_task(task, "unicycle", horizon=3), None)
    assert "int32_t q[NQ]" in xml_text and "OBS[NT][MAXO][5]" not in xml_text
    game = GameModel.from_task(task, "default", horizon=2, dynamics="pm", inputs=((1.0, 0.0),))
    with pytest.raises(InputError, match="not 'pm'"):
        export_uppaal(game, None)
