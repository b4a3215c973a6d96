"""The decision tree's UPPAAL function export, pasted into a model, passes our UPPAAL checker."""
from pathlib import Path

import pytest

from commonupproad.strategy import QTree
from commonupproad.uppaal.lang import check_model

SHARED = Path(__file__).resolve().parents[2].parent / "shared"


def _model(function: str, n_args: int) -> str:
    esc = function.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
    args = ", ".join(["1.0"] * n_args)
    return f"""<?xml version="1.0" encoding="utf-8"?>
<nta><declaration>{esc}
int a = 0;</declaration>
<template><name>T</name><location id="id0"><name>L</name></location><init ref="id0"/>
<transition><source ref="id0"/><target ref="id0"/><label kind="assignment">a = strategy({args})</label></transition>
</template><system>P = T();
system P;</system></nta>"""


@pytest.mark.skipif(not SHARED.exists(), reason="../shared is absent")
@pytest.mark.parametrize("name", ["traffic_light", "random_walk"])
@pytest.mark.parametrize("style", ["auto", "table"])
def test_uppaal_export_checks(name, style):
    qt = QTree.load(SHARED / f"strategies/{name}_qt_strategy.json")
    dt = qt.to_decision_tree().minimized()
    try:
        fn = dt.export("uppaal", style=style)
    except (TypeError, ValueError):
        pytest.skip(f"style {style!r} not offered")
    result = check_model(_model(fn, len(qt.statevars) + len(qt.pointvars)))
    assert result.ok, [str(d) for d in result.errors][:3]
