"""Mutated CommonRoad files: every numeric field of a scenario set to a hostile value, one at a time.

``numeric_fields(path)`` lists the fields (element text or the ``timeStepSize`` attribute) by position in the
document; ``mutate(path, field, value, out)`` writes a copy with that one field replaced; ``run_cli(args)``
runs the command line in this process and classifies its outcome. Used by tests/faults and by
benchmarks/fuzz.py.
"""
from __future__ import annotations

import contextlib
import functools
import io
import json
import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

HOSTILE_VALUES = ("nan", "inf", "-inf", "0", "-1", "1e308")
#: values no field may take: a run on them must end in exit 2 or the unmutated verdict
NON_FINITE_OR_HUGE = ("nan", "inf", "-inf", "1e308")
#: fields whose value must be positive: 0 and negatives must be rejected too
POSITIVE_TAGS = frozenset({"length", "width", "radius", "@timeStepSize"})


@dataclass(frozen=True)
class Field:
    index: int  # position of the element in document order
    tag: str  # element tag, or "@timeStepSize" for the root attribute
    owner: str  # innermost element with an id, e.g. "dynamicObstacle 42"
    original: str

    @property
    def kind(self) -> str:
        """The owner's element type and the tag: fields of one kind behave alike."""
        return f"{self.owner.split(' ')[0]}/{self.tag}"


def _is_number(text: Optional[str]) -> bool:
    try:
        float((text or "").strip())
        return True
    except ValueError:
        return False


def numeric_fields(path: Path) -> list[Field]:
    root = ET.parse(path).getroot()
    fields = []
    if "timeStepSize" in root.attrib:
        fields.append(Field(-1, "@timeStepSize", "commonRoad", root.attrib["timeStepSize"]))
    owners: dict[ET.Element, str] = {}

    def walk(el, owner):
        if "id" in el.attrib:
            owner = f"{el.tag} {el.attrib['id']}"
        owners[el] = owner
        for c in el:
            walk(c, owner)

    walk(root, "commonRoad")
    for i, el in enumerate(root.iter()):
        if len(el) == 0 and _is_number(el.text):
            fields.append(Field(i, el.tag, owners[el], el.text.strip()))
    return fields


def sample_fields(fields: list[Field], per_kind: int = 2) -> list[Field]:
    """A few fields of every kind (first and last of each), for a fast run."""
    by_kind: dict[str, list[Field]] = {}
    for f in fields:
        by_kind.setdefault(f.kind, []).append(f)
    out = []
    for group in by_kind.values():
        picks = group if len(group) <= per_kind else [group[k * (len(group) - 1) // max(per_kind - 1, 1)]
                                                      for k in range(per_kind)]
        out.extend(dict.fromkeys(picks))
    return out


def mutate(path: Path, field: Field, value: str, out: Path) -> Path:
    """The document of ``path`` with ``field`` set to ``value``, written to ``out``: the bytes
    :func:`mutate_by_tree` writes, joined from the document serialized once per file (the fuzz writes hundreds
    of mutants of one file)."""
    if field.index < 0:
        return mutate_by_tree(path, field, value, out)
    pieces, slots = _serialized(str(path), *_stamp(path))
    chunks = list(pieces)
    chunks[slots[field.index]] = _escape_text(value)
    out.write_bytes("".join(chunks).encode("utf-8"))
    return out


def _stamp(path: Path) -> tuple[int, int]:
    st = Path(path).stat()
    return st.st_mtime_ns, st.st_size


def _escape_text(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")  # as ElementTree writes text


@functools.lru_cache(maxsize=8)
def _serialized(path: str, _mtime_ns: int, _size: int) -> tuple[tuple[str, ...], dict[int, int]]:
    """The document as ElementTree writes it, split around the text of every numeric element: (pieces, element
    index -> position of its text among the pieces)."""
    tree = ET.parse(path)
    originals = {}
    for i, el in enumerate(tree.getroot().iter()):
        if len(el) == 0 and _is_number(el.text):
            originals[i] = el.text
            el.text = f"@@field{i}@@"
    buf = io.BytesIO()
    tree.write(buf, encoding="utf-8", xml_declaration=True)
    parts = re.split(r"@@field(\d+)@@", buf.getvalue().decode("utf-8"))
    pieces, slots = [], {}
    for k, part in enumerate(parts):
        if k % 2:
            slots[int(part)] = len(pieces)
            pieces.append(_escape_text(originals[int(part)]))
        else:
            pieces.append(part)
    assert len(slots) == len(originals)
    return tuple(pieces), slots


def mutate_by_tree(path: Path, field: Field, value: str, out: Path) -> Path:
    """:func:`mutate` the plain way: parse, set the one field, write."""
    tree = ET.parse(path)
    root = tree.getroot()
    if field.index < 0:
        root.set("timeStepSize", value)
    else:
        for i, el in enumerate(root.iter()):
            if i == field.index:
                el.text = value
                break
    tree.write(out, encoding="utf-8", xml_declaration=True)
    return out


@dataclass(frozen=True)
class Outcome:
    code: int
    stdout: str
    stderr: str

    @property
    def traceback(self) -> bool:
        return "Traceback" in self.stderr or "Traceback" in self.stdout

    @property
    def clean_error(self) -> bool:
        lines = [ln for ln in self.stderr.splitlines() if ln.strip()]
        return self.code == 2 and len(lines) == 1 and lines[0].startswith("error: ") and not self.traceback

    @property
    def internal(self) -> bool:
        return self.code not in (0, 1, 2, 3) or "internal error" in self.stderr or self.traceback


def run_cli(args: list[str]) -> Outcome:
    """``commonupproad ARGS`` in this process: exit code, stdout and stderr."""
    from commonupproad.cli import main

    out, err = io.StringIO(), io.StringIO()
    code = 0
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            main(list(args))
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        except BaseException as exc:  # noqa: BLE001 - anything escaping main is a fault of main
            import traceback

            traceback.print_exc(file=err)
            code = 99
            if isinstance(exc, KeyboardInterrupt):
                raise
    return Outcome(code, out.getvalue(), err.getvalue())


QUERIES = ("E[] !collide() && !offroad()", "A[] !collide() && !offroad()", "E<> collide()")


def verdicts(outcome: Outcome) -> tuple[str, ...]:
    return tuple(json.loads(line)["verdict"] for line in outcome.stdout.splitlines() if line.strip())


def query_args(path: Path, horizon: int = 3) -> list[str]:
    args = ["query", str(path), "--preset", "paper", "--horizon", str(horizon), "--json"]
    for q in QUERIES:
        args += ["-q", q]
    return args


def must_reject(field: Field, value: str) -> bool:
    """Whether no scenario may hold ``value`` in ``field`` (else the mutant is a different, legal scenario)."""
    if value in NON_FINITE_OR_HUGE:
        return True
    return field.tag in POSITIVE_TAGS and float(value) <= 0


def classify(field: Field, value: str, outcome: Outcome, reference: tuple[str, ...]) -> str:
    """clean_error | unchanged | internal | verdict_change | legal_change | unclean_error."""
    if outcome.internal:
        return "internal"
    if outcome.code == 2:
        return "clean_error" if outcome.clean_error else "unclean_error"
    got = verdicts(outcome)
    if got == reference:
        return "unchanged"
    return "verdict_change" if must_reject(field, value) else "legal_change"


def is_finite_number(text: str) -> bool:
    return math.isfinite(float(text))
