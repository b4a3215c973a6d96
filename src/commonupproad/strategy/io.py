"""Load, validate and save UPPAAL Stratego strategy files (the JSON of ``saveStrategy``).

The format (``"type": "state->regressor"``, ``"representation": "map"``)::

    {"version": 1.0, "type": "state->regressor", "representation": "map",
     "actions": {"0": "P.P->P.W { ... }", ..., "2": "WAIT"},
     "statevars": ["Light.cl"], "pointvars": ["x", "d * 10.000000"],
     "locationnames": {"P.location": {"0": "P", ...}},
     "regressors": {"(3)": {"type": "act->point->val", "representation": "simpletree",
                            "minimize": 1, "regressor": {"0": TREE, "1": TREE}}}}

* A regressor key lists the values of the ``statevars`` (the discrete part of the
  state), in ``statevars`` order: ``"(3)"``, ``"(4,0)"``.  When ``statevars`` is
  empty UPPAAL still writes one key, ``"(1)"``: it is a placeholder and such a
  file may have at most one regressor (which then applies to every state).
* ``TREE`` is a number (the Q-value, i.e. the expected cost or reward of the
  action), the string ``"inf"`` or ``"-inf"``, or a split
  ``{"var": i, "bound": b, "low": TREE, "high": TREE}`` where ``i`` indexes
  ``pointvars`` (an expression such as ``"d * 10.000000"`` is one variable whose
  value is that expression).  **Convention: ``low`` is taken when
  ``value <= bound``, ``high`` when ``value > bound``.**  This is the convention
  of the authors' own reader, the ``stratetrees`` package (``Node.get``:
  ``if state[self.var_id] <= self.bound: return self.low.get(state)``), which
  this package's tests use as the oracle.
* An action absent from a regressor is not allowed in that discrete state.
  ``minimize`` is 1 when the best action has the least Q-value, 0 when the
  greatest.

:func:`load_strategy` validates while loading: a malformed file raises
:class:`StrategyFileError` whose one-line message names the file and the JSON
path of the fault, e.g.
``s.json: regressors["(3)"].regressor["0"].low.var: expected an integer``.
The validated document is a plain ``dict`` with exactly the file's content, so
:func:`save_strategy` writes it back unchanged in content.
"""
from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

from ..errors import ArgumentError, InputError
from ..nesting import MAX_JSON_NESTING, json_nesting, nesting_message

__all__ = [
    "StrategyFileError",
    "load_strategy",
    "loads_strategy",
    "validate_strategy",
    "save_strategy",
    "dumps_strategy",
    "parse_key",
    "format_key",
    "parse_leaf",
]

_KEY_RE = re.compile(r"^\(\s*-?\d+\s*(,\s*-?\d+\s*)*\)$")


class StrategyFileError(InputError):
    """A strategy file that is missing, not JSON or not a valid UPPAAL strategy.

    ``json_path`` is the JSON path of the fault (``""`` for the whole file) and
    ``source`` the file name (or ``None``).
    """

    def __init__(self, detail: str, json_path: str = "", source: str | None = None) -> None:
        self.detail = detail
        self.json_path = json_path
        self.source = source
        parts = [p for p in (source, json_path) if p]
        message = ": ".join([*parts, detail])
        super().__init__(" ".join(message.split("\n")))


def _fail(path: str, detail: str) -> None:
    raise StrategyFileError(detail, path or "(root)")


def _member(path: str, name: str) -> str:
    return f"{path}.{name}" if path else name


def _item(path: str, key: Any) -> str:
    return f"{path}[{json.dumps(key)}]"


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _type_name(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, float)):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "an object"
    return type(value).__name__


def _get(obj: dict, path: str, name: str) -> Any:
    if name not in obj:
        _fail(_member(path, name), "missing")
    return obj[name]


def _expect_object(value: Any, path: str) -> dict:
    if not isinstance(value, dict):
        _fail(path, f"expected an object, got {_type_name(value)}")
    return value


def _expect_list(value: Any, path: str) -> list:
    if not isinstance(value, list):
        _fail(path, f"expected a list, got {_type_name(value)}")
    return value


def _expect_string(value: Any, path: str) -> str:
    if not isinstance(value, str):
        _fail(path, f"expected a string, got {_type_name(value)}")
    return value


def _expect_literal(value: Any, path: str, literal: str) -> None:
    if value != literal:
        _fail(path, f"expected {json.dumps(literal)}, got {json.dumps(value)[:60]}")


def _action_id(text: str, path: str) -> int:
    if not (isinstance(text, str) and text.isdigit() and text.isascii()):
        _fail(path, "expected an action id (a non-negative integer in a string)")
    return int(text)


def parse_key(key: str) -> tuple[int, ...]:
    """``"(4,0)"`` -> ``(4, 0)``; raises ``ValueError`` for anything else."""
    if not isinstance(key, str) or not _KEY_RE.match(key):
        raise ArgumentError(f"not a regressor key: {key!r}")
    return tuple(int(part) for part in key.strip()[1:-1].split(","))


def format_key(values: tuple[int, ...]) -> str:
    """``(4, 0)`` -> ``"(4,0)"`` (UPPAAL's spelling)."""
    return "(" + ",".join(str(int(v)) for v in values) + ")"


def parse_leaf(value: Any) -> float | None:
    """The Q-value of a leaf (number, ``"inf"``, ``"-inf"``), or ``None`` if ``value`` is no leaf."""
    if _is_number(value):
        value = float(value)
        return None if math.isnan(value) else value
    if value == "inf":
        return math.inf
    if value == "-inf":
        return -math.inf
    return None


def _validate_tree(tree: Any, path: str, n_pointvars: int) -> None:
    """Check one simpletree iteratively (trees may be deep)."""
    stack = [(tree, path, 1)]
    while stack:
        node, p, depth = stack.pop()
        if depth > MAX_JSON_NESTING:
            _fail(p, nesting_message(MAX_JSON_NESTING, "tree"))
        if isinstance(node, dict):
            for name in ("var", "bound", "low", "high"):
                _get(node, p, name)
            var = node["var"]
            if not _is_int(var):
                _fail(_member(p, "var"), f"expected an integer, got {_type_name(var)}")
            if not 0 <= var < n_pointvars:
                _fail(_member(p, "var"), f"{var} is out of range for {n_pointvars} pointvars")
            bound = node["bound"]
            if not _is_number(bound) or not math.isfinite(bound):
                _fail(_member(p, "bound"), f"expected a finite number, got {json.dumps(bound)[:60]}")
            stack.append((node["high"], _member(p, "high"), depth + 1))
            stack.append((node["low"], _member(p, "low"), depth + 1))
        elif parse_leaf(node) is None:
            _fail(p, f'expected a number, "inf", "-inf" or a split object, got {json.dumps(node)[:60]}')


def validate_strategy(doc: Any, source: str | None = None) -> dict:
    """Check ``doc`` (a parsed strategy file) and return it unchanged.

    Raises :class:`StrategyFileError` naming the JSON path of the first fault.
    """
    try:
        _validate(doc)
    except StrategyFileError as err:
        if source is not None:
            raise StrategyFileError(err.detail, err.json_path, source) from None
        raise
    return doc


def _validate(doc: Any) -> None:
    _expect_object(doc, "")
    version = _get(doc, "", "version")
    if not _is_number(version):
        _fail("version", f"expected a number, got {_type_name(version)}")
    _expect_literal(_get(doc, "", "type"), "type", "state->regressor")
    _expect_literal(_get(doc, "", "representation"), "representation", "map")

    actions = _expect_object(_get(doc, "", "actions"), "actions")
    for action, name in actions.items():
        _action_id(action, _item("actions", action))
        _expect_string(name, _item("actions", action))

    statevars = _expect_list(_get(doc, "", "statevars"), "statevars")
    for i, name in enumerate(statevars):
        _expect_string(name, f"statevars[{i}]")
    pointvars = _expect_list(_get(doc, "", "pointvars"), "pointvars")
    for i, name in enumerate(pointvars):
        _expect_string(name, f"pointvars[{i}]")

    if "locationnames" in doc:
        locations = _expect_object(doc["locationnames"], "locationnames")
        for process, names in locations.items():
            p = _item("locationnames", process)
            for index, name in _expect_object(names, p).items():
                _expect_string(name, _item(p, index))

    regressors = _expect_object(_get(doc, "", "regressors"), "regressors")
    if not statevars and len(regressors) > 1:
        _fail("regressors", f"{len(regressors)} regressors but no statevars to tell them apart")
    for key, regressor in regressors.items():
        p = _item("regressors", key)
        try:
            values = parse_key(key)
        except ValueError:
            _fail(p, 'expected a key like "(1)" or "(4,0)"')
        if statevars and len(values) != len(statevars):
            _fail(p, f"key has {len(values)} values but there are {len(statevars)} statevars")
        _expect_object(regressor, p)
        _expect_literal(_get(regressor, p, "type"), _member(p, "type"), "act->point->val")
        _expect_literal(_get(regressor, p, "representation"), _member(p, "representation"), "simpletree")
        minimize = _get(regressor, p, "minimize")
        if not (_is_int(minimize) and minimize in (0, 1)):
            _fail(_member(p, "minimize"), f"expected 0 or 1, got {json.dumps(minimize)[:60]}")
        trees = _expect_object(_get(regressor, p, "regressor"), _member(p, "regressor"))
        for action, tree in trees.items():
            tp = _item(_member(p, "regressor"), action)
            _action_id(action, tp)
            if action not in actions:
                _fail(tp, "unknown action id (not in actions)")
            _validate_tree(tree, tp, len(pointvars))


def _reject_constant(name: str) -> None:
    raise ArgumentError(f"non-standard JSON constant {name}")


def loads_strategy(text: str, source: str | None = None) -> dict:
    """Parse and validate a strategy from JSON text."""
    if json_nesting(text) > MAX_JSON_NESTING:
        raise StrategyFileError(nesting_message(MAX_JSON_NESTING, "JSON"), "", source)
    try:
        doc = json.loads(text, parse_constant=_reject_constant)
    except (ValueError, RecursionError) as err:
        raise StrategyFileError(f"not JSON: {err}", "", source) from None
    return validate_strategy(doc, source)


def load_strategy(path: str | Path) -> dict:
    """Read and validate a strategy file; see the module docstring."""
    from ..resources import read_text_file

    path = Path(path)
    if not path.exists():
        raise StrategyFileError("no such file", "", str(path))
    try:
        text = read_text_file(path, "strategy file")
    except InputError as err:
        raise StrategyFileError(f"cannot read: {err}", "", str(path)) from None
    return loads_strategy(text, str(path))


def dumps_strategy(doc: dict) -> str:
    """The JSON text of a (validated) strategy; ``loads_strategy`` gives ``doc`` back."""
    validate_strategy(doc)
    return json.dumps(doc, indent="\t", allow_nan=False) + "\n"


def save_strategy(doc: dict, path: str | Path) -> None:
    """Write ``doc`` as a UPPAAL strategy file (validated first; atomically: a whole file or none)."""
    from ..outputs import write_text_atomic

    write_text_atomic(path, dumps_strategy(doc))
