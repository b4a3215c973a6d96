"""Value types of the evaluator and the conversion between Python values and stored values.

Stored representation: ``int`` and ``bool`` scalars as Python ints/bools (ints always within their
declared range), ``double``/``clock`` as floats, arrays as lists, structs as lists in field order.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

from .runtime import INT32_MAX, INT32_MIN, EvaluationError

#: UPPAAL's plain ``int`` is int[-32768,32767]
INT_LO, INT_HI = -32768, 32767


@dataclass(frozen=True)
class VT:
    """A value type: int (with range), bool, double, clock, void, chan, array, struct."""

    kind: str
    lo: int = INT_LO
    hi: int = INT_HI
    elem: Optional["VT"] = None
    size: int = 0
    fields: tuple = ()  # ((name, VT), ...)
    const: bool = False
    hybrid: bool = False  # a ``hybrid clock`` (abstracted away by symbolic verification)

    @property
    def scalar(self) -> bool:
        return self.kind in ("int", "bool", "double", "clock")

    @property
    def numeric_kind(self) -> str:
        """'i' for int and bool, 'd' for double and clock, '' otherwise."""
        if self.kind in ("int", "bool"):
            return "i"
        if self.kind in ("double", "clock"):
            return "d"
        return ""

    def field_index(self, name: str) -> int:
        for i, (n, _) in enumerate(self.fields):
            if n == name:
                return i
        return -1

    def unconst(self) -> "VT":
        return VT(self.kind, self.lo, self.hi, self.elem, self.size, self.fields, False, self.hybrid)

    def with_const(self) -> "VT":
        return VT(self.kind, self.lo, self.hi, self.elem, self.size, self.fields, True, self.hybrid)

    def shape_equal(self, other: "VT") -> bool:
        """Same structure and ranges (constness ignored)."""
        if self.kind != other.kind:
            return False
        if self.kind == "int":
            return (self.lo, self.hi) == (other.lo, other.hi)
        if self.kind == "array":
            return self.size == other.size and self.elem.shape_equal(other.elem)
        if self.kind == "struct":
            return len(self.fields) == len(other.fields) and all(
                a[0] == b[0] and a[1].shape_equal(b[1]) for a, b in zip(self.fields, other.fields))
        return True

    def compatible(self, other: "VT") -> bool:
        """Whether values of ``other`` may be stored in ``self`` (range checks aside)."""
        a, b = self.numeric_kind, other.numeric_kind
        if a and b:
            return a == "d" or b == "i"
        if self.kind != other.kind:
            return False
        if self.kind == "array":
            return self.size == other.size and self.elem.compatible(other.elem)
        if self.kind == "struct":
            return len(self.fields) == len(other.fields) and all(
                x[0] == y[0] and x[1].compatible(y[1]) for x, y in zip(self.fields, other.fields))
        return self.kind == other.kind

    def describe(self) -> str:
        if self.kind == "int":
            if (self.lo, self.hi) == (INT_LO, INT_HI):
                return "int"
            return f"int[{self.lo},{self.hi}]"
        if self.kind == "array":
            return f"{self.elem.describe()}[{self.size}]"
        if self.kind == "struct":
            return "struct {" + "; ".join(f"{t.describe()} {n}" for n, t in self.fields) + "}"
        return self.kind


INT = VT("int")
INT32 = VT("int", INT32_MIN, INT32_MAX)
BOOL = VT("bool", 0, 1)
DOUBLE = VT("double")
VOID = VT("void")


def vt_of(t, node=None) -> VT:
    """The value type of the checker's type ``t`` (a :class:`~..lang.types.Type`): the one place the
    evaluator's value types (ranges checked on every store, shapes, constness) come from.  ``node`` (the
    declaration or expression) places the error when ``t`` has no value the evaluator can hold."""
    from .runtime import EvaluationError

    def fail(message: str):
        raise EvaluationError(message, getattr(node, "line", 0), getattr(node, "col", 0))

    if t is None:
        fail("internal error: a declaration or expression the checker did not type")
    k = t.kind
    if k == "int":
        out = VT("int", t.lo, t.hi) if t.lo is not None and t.hi is not None else INT
    elif k == "bool":
        out = BOOL
    elif k == "double":
        out = DOUBLE
    elif k == "clock":
        out = VT("clock", hybrid=t.hybrid)
    elif k in ("chan", "void"):
        out = VT(k)
    elif k == "struct":
        out = VT("struct", fields=tuple((n, vt_of(ft, node).unconst()) for n, ft in t.fields.items()))
    elif k == "array":
        if t.size is None:
            fail("array size must be a constant")
        if t.size <= 0:
            fail(f"array size {t.size} must be positive")
        out = VT("array", elem=vt_of(t.elem, node).unconst(), size=t.size)
    elif k == "scalar":
        fail("scalar sets cannot be evaluated")
    elif k == "string":
        fail("string values cannot be evaluated")
    else:
        fail(f"type '{k}' cannot be evaluated")
    return out.with_const() if t.const else out


def default_value(t: VT):
    if t.kind == "int":
        return 0 if t.lo <= 0 <= t.hi else t.lo
    if t.kind == "bool":
        return False
    if t.kind in ("double", "clock"):
        return 0.0
    if t.kind == "array":
        return [default_value(t.elem) for _ in range(t.size)]
    if t.kind == "struct":
        return [default_value(ft) for _, ft in t.fields]
    return None


def from_python(t: VT, value: Any, what: str):
    """A Python value (int/bool/float, lists, dicts for structs) checked and converted for type ``t``."""
    k = t.kind
    if k in ("int", "bool"):
        if isinstance(value, float) or not isinstance(value, (int, bool)) and not hasattr(value, "__index__"):
            raise EvaluationError(f"{what}: expected an integer for {t.describe()}, got {value!r}")
        v = int(value)
        if not t.lo <= v <= t.hi:
            raise EvaluationError(f"{what}: value {v} out of range [{t.lo},{t.hi}]")
        return bool(v) if k == "bool" else v
    if k in ("double", "clock"):
        try:
            return float(value)
        except (TypeError, ValueError):
            raise EvaluationError(f"{what}: expected a number for {k}, got {value!r}") from None
    if k == "array":
        if not isinstance(value, (list, tuple)) and not hasattr(value, "tolist"):
            raise EvaluationError(f"{what}: expected a sequence of {t.size} for {t.describe()}")
        seq = list(value.tolist() if hasattr(value, "tolist") else value)
        if len(seq) != t.size:
            raise EvaluationError(f"{what}: expected {t.size} elements, got {len(seq)}")
        return [from_python(t.elem, v, f"{what}[{i}]") for i, v in enumerate(seq)]
    if k == "struct":
        if isinstance(value, dict):
            names = [n for n, _ in t.fields]
            unknown = set(value) - set(names)
            if unknown or len(value) != len(names):
                raise EvaluationError(f"{what}: expected the fields {', '.join(names)}")
            return [from_python(ft, value[n], f"{what}.{n}") for n, ft in t.fields]
        if isinstance(value, (list, tuple)) and len(value) == len(t.fields):
            return [from_python(ft, v, f"{what}.{n}") for (n, ft), v in zip(t.fields, value)]
        raise EvaluationError(f"{what}: expected a dict of the fields of {t.describe()}")
    raise EvaluationError(f"{what}: values of type {k} cannot be set")


def to_python(t: VT, value: Any):
    """Stored value -> plain Python (lists for arrays, dicts for structs)."""
    if t.kind == "array":
        return [to_python(t.elem, v) for v in value]
    if t.kind == "struct":
        return {n: to_python(ft, v) for (n, ft), v in zip(t.fields, value)}
    if t.kind == "bool":
        return bool(value)
    return value


def check_value(t: VT, value: Any, pos: str):
    """Run-time conversion of a stored value of a compatible type into ``t`` (ranges checked)."""
    from .runtime import fail

    k = t.kind
    if k == "int":
        if not t.lo <= value <= t.hi:
            fail(f"value {int(value)} out of range [{t.lo},{t.hi}]", pos)
        return int(value)
    if k == "bool":
        if value not in (0, 1):
            fail(f"value {value} out of range [0,1] of bool", pos)
        return bool(value)
    if k in ("double", "clock"):
        return float(value)
    if k == "array":
        return [check_value(t.elem, v, pos) for v in value]
    if k == "struct":
        return [check_value(ft, v, pos) for (_, ft), v in zip(t.fields, value)]
    return value
