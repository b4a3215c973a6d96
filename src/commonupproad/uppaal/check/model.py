"""Read an UPPAAL ``nta`` XML document into plain Python objects."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Optional

from lxml import etree


@dataclass
class Label:
    kind: str
    text: str
    xml_line: Optional[int] = None


@dataclass
class Location:
    id: str
    name: str = ""
    labels: list = field(default_factory=list)
    urgent: bool = False
    committed: bool = False
    branchpoint: bool = False
    xml_line: Optional[int] = None


@dataclass
class Transition:
    id: str  # the id attribute, or "#n" (1-based order) when absent
    source: Optional[str]
    target: Optional[str]
    labels: list = field(default_factory=list)
    controllable: bool = True
    xml_line: Optional[int] = None


@dataclass
class Template:
    name: str
    parameter: str = ""
    declaration: str = ""
    locations: list = field(default_factory=list)
    branchpoints: list = field(default_factory=list)
    transitions: list = field(default_factory=list)
    init: Optional[str] = None
    xml_line: Optional[int] = None


@dataclass
class Query:
    formula: str
    comment: str = ""


@dataclass
class Model:
    declaration: str = ""
    templates: list = field(default_factory=list)
    system: str = ""
    queries: list = field(default_factory=list)


class ModelXmlError(Exception):
    def __init__(self, message: str, line: int = 0, col: int = 0):
        super().__init__(message)
        self.message = message
        self.line = line
        self.col = col


def _text(el) -> str:
    return "" if el is None or el.text is None else el.text


def _labels(el) -> list:
    return [Label(lb.get("kind", ""), _text(lb), lb.sourceline) for lb in el.findall("label")]


def load_xml(source) -> etree._Element:
    """``source`` is a path, a path-like, or XML text (str/bytes starting with '<')."""
    parser = etree.XMLParser(resolve_entities=False, no_network=True, remove_comments=True)
    try:
        if isinstance(source, bytes):
            return etree.fromstring(source, parser)
        if isinstance(source, str) and source.lstrip().startswith("<"):
            return etree.fromstring(source.encode("utf-8") if "encoding=" in source[:100] else source, parser)
        path = os.fspath(source)
        return etree.parse(path, parser).getroot()
    except etree.XMLSyntaxError as e:
        line, col = (e.position if e.position else (0, 0))
        msg = str(e.msg if hasattr(e, "msg") else e).splitlines()[0] if str(e) else "malformed XML"
        raise ModelXmlError(f"malformed XML: {msg}", line, col) from None


def read_model(source) -> Model:
    root = load_xml(source)
    if root.tag != "nta":
        raise ModelXmlError(f"root element is <{root.tag}>, expected <nta>", root.sourceline or 0, 0)
    m = Model(declaration=_text(root.find("declaration")), system=_text(root.find("system")))
    for t in root.findall("template"):
        tm = Template(_text(t.find("name")).strip(), _text(t.find("parameter")),
                      _text(t.find("declaration")), xml_line=t.sourceline)
        for loc in t.findall("location"):
            tm.locations.append(Location(
                loc.get("id", ""), _text(loc.find("name")).strip(), _labels(loc),
                loc.find("urgent") is not None, loc.find("committed") is not None,
                xml_line=loc.sourceline))
        for bp in t.findall("branchpoint"):
            tm.branchpoints.append(Location(bp.get("id", ""), branchpoint=True, xml_line=bp.sourceline))
        init = t.find("init")
        if init is not None:
            tm.init = init.get("ref")
        for n, tr in enumerate(t.findall("transition"), 1):
            src = tr.find("source")
            dst = tr.find("target")
            tm.transitions.append(Transition(
                tr.get("id") or f"#{n}",
                None if src is None else src.get("ref"),
                None if dst is None else dst.get("ref"),
                _labels(tr), tr.get("controllable", "true") != "false", tr.sourceline))
        m.templates.append(tm)
    queries = root.find("queries")
    if queries is not None:
        for q in queries.findall("query"):
            m.queries.append(Query(_text(q.find("formula")), _text(q.find("comment"))))
    return m
