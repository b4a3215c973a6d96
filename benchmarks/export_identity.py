"""The UPPAAL export of every preset, written to a folder, and two such folders compared byte by byte.

    python benchmarks/export_identity.py dump DIR [--shared ../shared]
    python benchmarks/export_identity.py compare BEFORE AFTER

``dump`` exports each demo scenario under its own settings, the ``paper``, ``default`` and ``unicycle``
presets, continuous time, circle collision with nondeterministic opponents, the paper's dynamics with
three-step periods and opponents, the centre-distance test outside the paper preset, and two of the
paper's scenarios at small horizons; it prints a hash per model.  ``compare`` lists the models whose XML
or query file differ (run ``dump`` on a tree before and after a change of the export).
"""
from __future__ import annotations

import argparse
import hashlib
import sys
import tempfile
from pathlib import Path

PAPER_SCENARIOS = ("DEU_A9-2_1_T-1.xml", "ZAM_Tutorial-1_2_T-1.xml")


def cases(shared: Path) -> dict:
    from commonupproad.game import GameModel
    from commonupproad.game.options import preset
    from commonupproad.scenario.demos import DEMOS, write_demo
    from commonupproad.scenario.loader import load_task

    folder = Path(tempfile.mkdtemp())
    out = {}
    for name in DEMOS:
        task = load_task(write_demo(name, folder))
        out[f"{name}-demo"] = lambda task=task, name=name: GameModel(task, DEMOS[name].options().with_(horizon=3))
        for p in ("paper", "default", "unicycle"):
            out[f"{name}-{p}"] = lambda task=task, p=p: GameModel.from_task(task, p, horizon=3)
        for p in ("default", "unicycle"):
            out[f"{name}-{p}-continuous"] = lambda task=task, p=p: GameModel(task, preset(p, time="continuous",
                                                                                          horizon=2))
        out[f"{name}-circles-opponents"] = lambda task=task: GameModel.from_task(
            task, "default", horizon=2, collision="circles", opponents="nondeterministic")
        out[f"{name}-paper-k3-opponents"] = lambda task=task: GameModel.from_task(
            task, "paper", horizon=3, period_steps=3, opponents="nondeterministic")
        out[f"{name}-default-centre-distance"] = lambda task=task: GameModel.from_task(
            task, "default", horizon=2, collision="centre-distance")
    for f in PAPER_SCENARIOS:
        path = shared / "scenarios" / "paper" / f
        if path.exists():
            task = load_task(path)
            out[f"{f}-paper"] = lambda task=task: GameModel.from_task(task, "paper", horizon=3)
            out[f"{f}-default"] = lambda task=task: GameModel.from_task(task, "default", horizon=2)
    return out


def dump(folder: Path, shared: Path) -> int:
    from commonupproad.uppaal.export import export_uppaal

    folder.mkdir(parents=True, exist_ok=True)
    for key, make in cases(shared).items():
        xml, q = export_uppaal(make(), None)
        (folder / f"{key}.xml").write_text(xml, encoding="utf-8")
        (folder / f"{key}.q").write_text(q, encoding="utf-8")
        print(f"{key:40s} {hashlib.sha1(xml.encode()).hexdigest()[:12]} {len(xml):>9d} bytes")
    return 0


def compare(before: Path, after: Path) -> int:
    names = sorted({p.name for p in before.iterdir()} | {p.name for p in after.iterdir()})
    differ = [n for n in names if not (before / n).is_file() or not (after / n).is_file()
              or (before / n).read_bytes() != (after / n).read_bytes()]
    for n in differ:
        print(f"differs: {n}")
    print(f"{len(names) - len(differ)} of {len(names)} files identical")
    return 1 if differ else 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="command", required=True)
    d = sub.add_parser("dump")
    d.add_argument("folder", type=Path)
    d.add_argument("--shared", type=Path, default=Path(__file__).resolve().parents[1].parent / "shared")
    c = sub.add_parser("compare")
    c.add_argument("before", type=Path)
    c.add_argument("after", type=Path)
    a = ap.parse_args(argv)
    if a.command == "dump":
        return dump(a.folder, a.shared)
    if not a.before.is_dir() or not a.after.is_dir():
        print("compare needs two folders written by dump", file=sys.stderr)
        return 2
    return compare(a.before, a.after)


if __name__ == "__main__":
    sys.exit(main())
