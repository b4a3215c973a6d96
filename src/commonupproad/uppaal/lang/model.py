"""Read an UPPAAL ``nta`` XML document into plain Python objects."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Optional

from lxml import etree

from ...errors import Error


@dataclass
class Label:
    kind: str
    text: str
    xml_line: Optional[int] = None
    origin: Optional[int] = None  # offset of the text's first character in the XML source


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
    parameter_origin: Optional[int] = None
    declaration_origin: Optional[int] = None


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
    source: Optional["SourceMap"] = None  # absolute positions in the XML file, when its text is known
    declaration_origin: Optional[int] = None
    system_origin: Optional[int] = None


class SourceMap:
    """Maps a position inside an element's (decoded) text back to ``line:column`` of the XML source.

    lxml gives only the start tag's line; the text begins after that tag's ``>``.  Walking the raw text,
    an entity (``&lt;``) or a CR LF is one decoded character and CDATA markers are none.
    """

    def __init__(self, raw: str):
        self.raw = raw
        self._line_starts = [0]
        for i, ch in enumerate(raw):
            if ch == "\n":
                self._line_starts.append(i + 1)

    def text_origin(self, el) -> Optional[int]:
        """Offset of the first character of ``el``'s text (None if it cannot be found)."""
        line = el.sourceline
        if not line or line > len(self._line_starts):
            return None
        tag = el.tag if isinstance(el.tag, str) else ""
        i = self.raw.find("<" + tag, self._line_starts[line - 1])
        if i < 0:
            return None
        quote = None
        for j in range(i + 1 + len(tag), len(self.raw)):
            ch = self.raw[j]
            if quote:
                quote = None if ch == quote else quote
            elif ch in "\"'":
                quote = ch
            elif ch == ">":
                return None if self.raw[j - 1] == "/" else j + 1
        return None

    def position(self, origin: int, line: int, col: int) -> tuple[int, int]:
        """(line, column), 1-based, in the XML source of the text position ``line:col`` (1-based)."""
        raw, i, dl, dc, n = self.raw, origin, 1, 1, len(self.raw)
        cdata = False
        while i < n and (dl, dc) != (line, col):
            if cdata:
                if raw.startswith("]]>", i):
                    cdata, i = False, i + 3
                    continue
            elif raw.startswith("<![CDATA[", i):
                cdata, i = True, i + 9
                continue
            elif raw[i] == "&":
                end = raw.find(";", i)
                i = end + 1 if 0 < end - i <= 10 else i + 1
                dc += 1
                continue
            if raw.startswith("\r\n", i):
                i += 2
                dl, dc = dl + 1, 1
                continue
            dl, dc = (dl + 1, 1) if raw[i] in "\r\n" else (dl, dc + 1)
            i += 1
        return self.line_col(i)

    def line_col(self, offset: int) -> tuple[int, int]:
        import bisect

        k = bisect.bisect_right(self._line_starts, offset) - 1
        return k + 1, offset - self._line_starts[k] + 1


class ModelXmlError(Error):
    def __init__(self, message: str, line: int = 0, col: int = 0):
        super().__init__(message)
        self.message = message
        self.line = line
        self.col = col


def _text(el) -> str:
    return "" if el is None or el.text is None else el.text


def _origin(src: Optional[SourceMap], el) -> Optional[int]:
    return None if src is None or el is None else src.text_origin(el)


def _labels(el, src: Optional[SourceMap] = None) -> list:
    return [Label(lb.get("kind", ""), _text(lb), lb.sourceline, _origin(src, lb)) for lb in el.findall("label")]


def _raw_text(source) -> Optional[str]:
    """The XML source as text, for absolute positions (None when it cannot be read as text)."""
    try:
        if isinstance(source, bytes):
            return source.decode("utf-8")
        if isinstance(source, str) and source.lstrip().startswith("<"):
            return source
        with open(os.fspath(source), encoding="utf-8") as f:
            return f.read()
    except (OSError, UnicodeDecodeError, TypeError):
        return None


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
    raw = _raw_text(source)
    smap = SourceMap(raw) if raw is not None else None
    m = Model(declaration=_text(root.find("declaration")), system=_text(root.find("system")), source=smap,
              declaration_origin=_origin(smap, root.find("declaration")),
              system_origin=_origin(smap, root.find("system")))
    for t in root.findall("template"):
        tm = Template(_text(t.find("name")).strip(), _text(t.find("parameter")),
                      _text(t.find("declaration")), xml_line=t.sourceline,
                      parameter_origin=_origin(smap, t.find("parameter")),
                      declaration_origin=_origin(smap, t.find("declaration")))
        for loc in t.findall("location"):
            tm.locations.append(Location(
                loc.get("id", ""), _text(loc.find("name")).strip(), _labels(loc, smap),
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
                _labels(tr, smap), tr.get("controllable", "true") != "false", tr.sourceline))
        m.templates.append(tm)
    queries = root.find("queries")
    if queries is not None:
        for q in queries.findall("query"):
            m.queries.append(Query(_text(q.find("formula")), _text(q.find("comment"))))
    return m
