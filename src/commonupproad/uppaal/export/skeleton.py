"""The XML skeleton every exported model shares: the ``nta`` document (declaration, templates, system,
the queries), the controller's template with one controllable edge per action, the query file, and the
UPPAAL declaration texts kept as package data (``declarations/*.c``)."""
from __future__ import annotations

from functools import lru_cache
from importlib.resources import files
from xml.sax.saxutils import escape

QUERIES = (
    "E[] !collide() && !offroad()",
    "strategy safe = control: A[] !collide() && !offroad()",
    "strategy reach = maxE(reward)[<=MAXT]: <> goal()",
    "A[] !collide() && !offroad() under reach",
    "A<> goal() under reach",
    "strategy reachS = maxE(reward)[<=MAXT]: <> goal() under safe",
)

#: the functions the queries rely on (declared in the global declaration)
QUERY_FUNCTIONS = ("collide", "offroad", "goal", "step", "can_act", "dist_goal")

DOCTYPE = ("<!DOCTYPE nta PUBLIC '-//Uppaal Team//DTD Flat System 1.6//EN' "
           "'http://www.it.uu.se/research/group/darts/uppaal/flat-1_6.dtd'>")

#: the package-data folder of the UPPAAL declaration texts
DECLARATIONS = "declarations"
#: a line ``// #include "NAME.c"`` in a declaration file stands for that file's text
INCLUDE = '// #include "'


@lru_cache(maxsize=None)
def declaration(name: str) -> str:
    """The UPPAAL declaration text ``declarations/NAME`` (its ``// #include "F.c"`` lines expanded)."""
    text = files(__package__).joinpath(DECLARATIONS, name).read_text(encoding="utf-8")
    if INCLUDE not in text:
        return text
    out = []
    for line in text.splitlines(keepends=True):
        if line.startswith(INCLUDE):
            out.append(declaration(line[len(INCLUDE):].split('"', 1)[0]))
        else:
            out.append(line)
    return "".join(out)


def declaration_names() -> list[str]:
    """Every declaration file of the package."""
    return sorted(p.name for p in files(__package__).joinpath(DECLARATIONS).iterdir() if p.name.endswith(".c"))


def query_text() -> str:
    return "\n".join(QUERIES) + "\n"


def nta(decl: str, templates: str, system: str) -> str:
    """The model document: global declaration, templates (XML text), system line and the queries."""
    queries = "".join(f"\t\t<query>\n\t\t\t<formula>{escape(q)}</formula>\n\t\t\t<comment/>\n\t\t</query>\n"
                      for q in QUERIES)
    return ('<?xml version="1.0" encoding="utf-8"?>\n' + DOCTYPE + "\n<nta>\n"
            f"\t<declaration>{escape(decl)}</declaration>\n{templates}"
            f"\t<system>{escape(system)}</system>\n\t<queries>\n{queries}\t</queries>\n</nta>\n")


def controller_edges(names) -> str:
    """One controllable self-loop of ``Controller.Choose`` per action ``a``: guard ``can_act(a)``,
    ``chooseEgo?``, ``act = a``; the action's name as the edge's comment."""
    out = []
    for a, name in enumerate(names):
        y = 40 + 60 * a
        out.append(
            f'\t\t<transition id="ct{a}" controllable="true"><source ref="c0"/><target ref="c0"/>\n'
            f'\t\t\t<label kind="guard" x="40" y="{y}">can_act({a})</label>\n'
            f'\t\t\t<label kind="synchronisation" x="40" y="{y + 16}">chooseEgo?</label>\n'
            f'\t\t\t<label kind="assignment" x="40" y="{y + 32}">act = {a}</label>\n'
            f'\t\t\t<label kind="comments" x="40" y="{y + 48}">{escape(name)}</label>\n'
            f'\t\t\t<nail x="30" y="{y}"/><nail x="30" y="{y + 30}"/></transition>\n')
    return "".join(out)


def controller_template(names) -> str:
    return ("\t<template>\n\t\t<name>Controller</name>\n"
            "\t\t<location id=\"c0\" x=\"0\" y=\"0\"><name x=\"-10\" y=\"-34\">Choose</name></location>\n"
            "\t\t<init ref=\"c0\"/>\n" + controller_edges(names) + "\t</template>\n")
