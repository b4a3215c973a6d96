"""Small UPPAAL ``nta`` documents written in tests, and where the shared models are."""
from pathlib import Path

#: ../shared/uppaal next to the project root (tests skip when it is absent)
SHARED = str(Path(__file__).resolve().parents[2].parent / "shared" / "uppaal")


def esc(text):
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def nta(glob_decl="", templates="", system="system P;"):
    glob_decl, system = esc(glob_decl), esc(system)
    return f"""<?xml version="1.0" encoding="utf-8"?>
<nta><declaration>{glob_decl}</declaration>{templates}<system>{system}</system></nta>"""


def template(name="P", params="", decl="", locs='<location id="id0"><name>A</name></location>',
             init="id0", trans=""):
    p = f"<parameter>{esc(params)}</parameter>" if params else ""
    decl = esc(decl)
    i = f'<init ref="{init}"/>' if init else ""
    return f"<template><name>{name}</name>{p}<declaration>{decl}</declaration>{locs}{i}{trans}</template>"


def edge(src="id0", dst="id0", tid="e1", **labels):
    ls = "".join(f'<label kind="{k}">{esc(v)}</label>' for k, v in labels.items())
    return f'<transition id="{tid}"><source ref="{src}"/><target ref="{dst}"/>{ls}</transition>'


def perturbed_paper_model(text: str, seed: int, rel: float = 0.03) -> str:
    """A copy of a paper model whose obstacle trajectories are moved: every double literal on a
    ``const ... trajectory`` line of the system declarations is scaled by 1 + U(-rel, rel)."""
    import random
    import re

    rng = random.Random(seed)
    a, b = text.index("<system>"), text.index("</system>")

    def line(ln: str) -> str:
        if "const" not in ln or "trajectory" not in ln:
            return ln
        return re.sub(r"-?\d+\.\d+(?:e-?\d+)?",
                      lambda m: repr(round(float(m.group()) * (1 + rng.uniform(-rel, rel)), 4)), ln)

    return text[:a] + "\n".join(line(ln) for ln in text[a:b].split("\n")) + text[b:]
