"""read_scenario parses the file once and gives what commonroad-io's own reader gives."""
import random
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from commonroad.common.file_reader import CommonRoadFileReader

from commonupproad.scenario import loader
from commonupproad.scenario.demos import DEMOS, write_demo

SHARED = Path(__file__).resolve().parents[2].parent / "shared" / "scenarios"


def _same(path):
    ours = loader.read_scenario(path)
    theirs = CommonRoadFileReader(str(path)).open()
    assert ours[0] == theirs[0]
    assert ours[1] == theirs[1]
    assert [o.obstacle_id for o in ours[0].obstacles] == [o.obstacle_id for o in theirs[0].obstacles]


@pytest.mark.parametrize("name", sorted(DEMOS))
def test_demo_read_as_commonroad_reads_it(tmp_path, name):
    _same(write_demo(name, tmp_path))


def test_perturbed_copy_read_as_commonroad_reads_it(tmp_path):
    """A copy of a demo with every obstacle's x positions moved by a seeded random offset."""
    src = write_demo(sorted(DEMOS)[0], tmp_path)
    tree = ET.parse(src)
    rng = random.Random(7)
    moved = 0
    for obstacle in tree.getroot().iter("dynamicObstacle"):
        dx = rng.uniform(-2, 2)
        for x in obstacle.iter("x"):
            if x.text is not None and x.text.strip():
                x.text = repr(float(x.text) + dx)
                moved += 1
    out = tmp_path / "perturbed.xml"
    tree.write(out)
    _same(out)


def test_file_parsed_once(tmp_path, monkeypatch):
    path = write_demo(sorted(DEMOS)[0], tmp_path)
    calls = []
    real = ET.parse
    monkeypatch.setattr(ET, "parse", lambda *a, **k: calls.append(a) or real(*a, **k))
    loader.read_scenario(path)
    assert len(calls) == 1


@pytest.mark.skipif(not SHARED.is_dir(), reason="shared scenarios not present")
def test_shared_files_read_as_commonroad_reads_them():
    files = sorted(SHARED.glob("*/*.xml"))
    assert files
    for f in files[:6]:
        _same(f)
