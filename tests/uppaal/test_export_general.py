"""The UPPAAL export of the general games (KS / unicycle, K-step periods, exact / circles collision,
nondeterministic opponents): checker-valid models, the templates, the paper's queries verbatim,
constants bit-identical to the engine's data, and one-line InputErrors for what is not exportable."""
from __future__ import annotations

import re
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from commonupproad.errors import InputError
from commonupproad.game import GameModel
from commonupproad.game.options import preset
from commonupproad.query import parse_query, parse_query_file
from commonupproad.scenario.demos import DEMOS
from commonupproad.scenario.loader import load_task
from commonupproad.uppaal.lang import check_model
from commonupproad.uppaal.export import QUERIES, QUERY_FUNCTIONS, export_uppaal

EXTRA_FUNCTIONS = ("collide_now", "offroad_now", "goal_now", "goal_safe", "set_move", "any_act")

CASES = {
    "overtake-default": ("overtake", None, {}),
    "tjunction-default": ("tjunction", None, {}),
    "overtake-unicycle": ("overtake", "unicycle", {"horizon": 4}),
    "overtake-circles-nondeterministic": ("overtake", None, {"collision": "circles", "opponents": "nondeterministic"}),
    "tjunction-unicycle-nondeterministic": ("tjunction", "unicycle", {"opponents": "nondeterministic", "horizon": 3,
                                                              "max_opponents": 2}),
    "overtake-paper-k3-nondeterministic": ("overtake", "paper", {"period_steps": 3, "opponents": "nondeterministic"}),
    "tjunction-default-centre-distance": ("tjunction", None, {"collision": "centre-distance", "horizon": 4}),
}


def _game(demo_dir, name, preset_name, overrides):
    task = load_task(demo_dir[name])
    if preset_name is None:
        return GameModel(task, DEMOS[name].options().with_(**overrides))
    return GameModel.from_task(task, preset_name, **overrides)


def _doubles(decl: str, name: str) -> np.ndarray:
    m = re.search(r"const (?:double|int|int32_t|bool) " + re.escape(name) + r"(?:\[[^\]]*\])+ = (\{.*?\});", decl,
                  flags=re.S)
    assert m, f"{name} not declared"
    return np.array([float(v) for v in re.findall(r"-?\d+(?:\.\d+)?(?:e-?\d+)?", m.group(1))])


def _const(decl: str, name: str) -> float:
    m = re.search(r"const (?:int|double) " + re.escape(name) + r" = (-?[\d.e-]+);", decl)
    assert m, f"{name} not declared"
    return float(m.group(1))


@pytest.mark.parametrize("case", list(CASES))
def test_export_is_valid(demo_dir, tmp_path, case):
    name, preset_name, overrides = CASES[case]
    game = _game(demo_dir, name, preset_name, overrides)
    xml_path, q_path = tmp_path / "model.xml", tmp_path / "model.q"
    xml_text, q_text = export_uppaal(game, xml_path, q_path)
    assert xml_path.read_text() == xml_text and q_path.read_text() == q_text
    result = check_model(xml_text)
    assert result.ok and not result.errors, "\n".join(str(e) for e in result.errors)

    root = ET.fromstring(xml_text.split("\n", 2)[2])
    decl = root.find("declaration").text
    for fn in QUERY_FUNCTIONS + EXTRA_FUNCTIONS:
        assert re.search(r"\b(bool|void|double|int)\s+" + fn + r"\(", decl), fn
    # templates: cycle manager, controller, dynamics, opponents
    names = {t.find("name").text for t in root.findall("template")}
    n_opp = game.opponents.count
    assert names == {"Decisions", "Controller", "Dynamics"} | ({"Opponent"} if n_opp else set())
    controllable = [t for t in root.iter("transition") if t.get("controllable") == "true"]
    assert len(controllable) == game.n_actions
    for a, edge in enumerate(controllable):
        labels = {lab.get("kind"): lab.text for lab in edge.findall("label")}
        assert labels["guard"] == f"can_act({a})" and labels["assignment"] == f"act = {a}"
        assert labels["synchronisation"] == "chooseEgo?"
    system = root.find("system").text
    if n_opp:
        opp = next(t for t in root.findall("template") if t.find("name").text == "Opponent")
        (edge,) = opp.findall("transition")
        labels = {lab.get("kind"): lab.text for lab in edge.findall("label")}
        assert edge.get("controllable") == "false"
        assert labels["select"] == "m : int[0,NACC-1]" and labels["synchronisation"] == "chooseOpp?"
        assert _const(decl, "NACC") == len(game.options.opponent_accelerations)
        for i in range(n_opp):
            assert f"Opp{i} = Opponent({i});" in system
    # the six queries, verbatim in the model and the .q file
    assert [f.text for f in root.iter("formula")] == list(QUERIES)
    assert [q.text for q in parse_query_file(q_text).queries] == list(QUERIES)
    for q in QUERIES:
        parse_query(q)

    # constants are the engine's data, bit for bit
    assert _const(decl, "K") == game.k and _const(decl, "MAXT") == game.horizon and _const(decl, "T0") == game.t0
    assert _doubles(decl, "Q0").astype(np.int64).tolist() == game.initial_state().tolist()
    np.testing.assert_array_equal(_doubles(decl, "SEG").reshape(-1, 4), game.predicates.road.segments)
    np.testing.assert_array_equal(_doubles(decl, "INPUT").reshape(-1, 2), np.array(game.options.inputs))
    np.testing.assert_array_equal(_doubles(decl, "RES"), game.dynamics.resolution())
    table = game.predicates.table
    off = _doubles(decl, "OBS_OFF").astype(int)
    assert len(off) == game.horizon * game.k + 2
    for i in range(len(off) - 1):
        r = table.row(game.t0 + i)
        assert off[i + 1] - off[i] == table.offsets[r + 1] - table.offsets[r]
    if off[-1]:
        counts = _doubles(decl, "OBS_N").astype(int)
        xs = _doubles(decl, "OBS_X").reshape(len(counts), -1)
        r = table.row(game.t0)
        p = int(table.offsets[r])
        np.testing.assert_array_equal(xs[0, :counts[0]], table.polys[p, :counts[0], 0])


def test_checker_rejects_a_broken_export(demo_dir):
    game = _game(demo_dir, "overtake", None, {})
    xml_text, _ = export_uppaal(game, None)
    broken = xml_text.replace("ks_rk4(x, y, d, v, p, vd, acc, h)", "ks_rk4(x, y, d, v, vd, acc, h)", 1)
    assert broken != xml_text
    result = check_model(broken)
    assert not result.ok and "expects 8 arguments" in str(result.errors[0])


def test_pm_is_not_exportable(demo_dir, tmp_path):
    task = load_task(demo_dir["overtake"])
    game = GameModel(task, preset("default", horizon=2, dynamics="pm", inputs=((1.0, 0.0), (0.0, 0.0))))
    message = "UPPAAL export supports the dynamics ks, unicycle, paper, not 'pm'"
    with pytest.raises(InputError, match=re.escape(message)):
        export_uppaal(game, tmp_path / "m.xml", tmp_path / "m.q")
    assert not (tmp_path / "m.xml").exists() and not (tmp_path / "m.q").exists()


def test_paper_preset_keeps_the_paper_model(demo_dir):
    """Only the paper preset's exact settings give the paper's own model; a variant gets the general one."""
    task = load_task(demo_dir["overtake"])
    paper, _ = export_uppaal(GameModel.from_task(task, "paper"), None)
    variant, _ = export_uppaal(GameModel.from_task(task, "paper", period_steps=2), None)
    assert "OBS[NT][MAXO][5]" in paper and "int32_t q[NQ]" not in paper
    assert "int32_t q[NQ]" in variant and "const int K = 2;" in variant
