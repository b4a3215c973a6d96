"""The UPPAAL declaration texts of the export are package data: each parses with the language front end,
and each is part of an exported model that the front end's checker accepts."""
from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from commonupproad.game import GameModel
from commonupproad.game.options import preset
from commonupproad.scenario.loader import load_task
from commonupproad.uppaal.export import export_uppaal
from commonupproad.uppaal.export.skeleton import declaration, declaration_names
from commonupproad.uppaal.lang import check_model
from commonupproad.uppaal.lang.parser import parse_declarations

ROOT = Path(__file__).resolve().parents[2]

#: games whose models together use every declaration file
GAMES = {
    "paper": lambda task: GameModel.from_task(task, "paper", horizon=2),
    "ks": lambda task: GameModel.from_task(task, "default", horizon=2),
    "unicycle-circles-opponents": lambda task: GameModel.from_task(task, "unicycle", horizon=2, collision="circles",
                                                                    opponents="nondeterministic"),
    "paper-dynamics-k3": lambda task: GameModel.from_task(task, "paper", horizon=2, period_steps=3,
                                                          opponents="nondeterministic"),
    "ks-continuous": lambda task: GameModel(task, preset("default", time="continuous", horizon=2)),
    "unicycle-continuous": lambda task: GameModel(task, preset("unicycle", time="continuous", horizon=2)),
}


def test_the_declarations_are_package_data():
    names = declaration_names()
    assert "circles.c" in names and len(names) >= 10
    assert '"commonupproad.uppaal.export" = ["declarations/*.c"]' in (ROOT / "pyproject.toml").read_text()


@pytest.mark.parametrize("name", declaration_names())
def test_each_declaration_parses(name):
    decls, _ = parse_declarations(declaration(name))
    assert decls, name


@pytest.fixture(scope="module")
def declarations_of_models(demo_dir):
    task = load_task(demo_dir["overtake"])
    out = {}
    for key, make in GAMES.items():
        xml_text, _ = export_uppaal(make(task), None)
        result = check_model(xml_text)
        assert result.ok, (key, [str(e) for e in result.errors[:3]])
        out[key] = ET.fromstring(xml_text.split("\n", 2)[2]).find("declaration").text
    return out


@pytest.mark.parametrize("name", declaration_names())
def test_each_declaration_is_in_a_checked_model(declarations_of_models, name):
    # markers and placeholders are replaced per game: every piece between them counts
    pieces = [p for p in _split_markers(declaration(name)) if p.strip()]
    assert pieces
    for piece in pieces:
        assert any(piece in decl for decl in declarations_of_models.values()), (name, piece[:80])


#: what the export puts in per game: marker lines ``// @...`` and the placeholders of general.py
_PLACEHOLDERS = re.compile(r"^// @.*\n|= Q0;|COLLIDE_TABLE|PAIRWISE", flags=re.M)


def _split_markers(text: str) -> list[str]:
    return _PLACEHOLDERS.split(text)
