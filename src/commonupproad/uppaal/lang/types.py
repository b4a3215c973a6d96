"""Types, symbols and built-ins of the UPPAAL language as the checker sees them."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Optional

NUMERIC = frozenset({"int", "bool", "double", "clock", "rate", "error"})
INTLIKE = frozenset({"int", "bool", "error"})


@dataclass(eq=False)
class Type:
    kind: str  # int bool double clock chan void struct array scalar string rate error
    lo: Optional[int] = None
    hi: Optional[int] = None
    elem: Optional["Type"] = None
    size: Optional[int] = None
    fields: dict = field(default_factory=dict)
    const: bool = False
    hybrid: bool = False
    broadcast: bool = False
    urgent: bool = False
    meta: bool = False
    name: str = ""  # typedef name, for messages

    def with_(self, **kw) -> "Type":
        return replace(self, **kw)

    @property
    def bounded(self) -> bool:
        return (self.kind == "int" and self.lo is not None and self.hi is not None) or self.kind == "scalar"


ERROR = Type("error")
INT = Type("int")
BOOL = Type("bool")
DOUBLE = Type("double")
CLOCK = Type("clock")
VOID = Type("void")
STRING = Type("string")
RATE = Type("rate")


def describe(t: Type) -> str:
    pre = "const " if t.const else ""
    if t.kind == "array":
        size = "" if t.size is None else str(t.size)
        return f"{pre}{describe(t.elem)}[{size}]"
    if t.name:
        return pre + t.name
    if t.kind == "int" and t.lo is not None:
        return f"{pre}int[{t.lo},{t.hi}]"
    if t.kind == "clock" and t.hybrid:
        return pre + "hybrid clock"
    if t.kind == "chan":
        return pre + ("broadcast " if t.broadcast else "") + ("urgent " if t.urgent else "") + "chan"
    if t.kind == "struct":
        return pre + "struct {" + ", ".join(t.fields) + "}"
    if t.kind == "rate":
        return "clock rate"
    return pre + t.kind


def same_type(a: Type, b: Type) -> bool:
    if a.kind == "error" or b.kind == "error":
        return True
    if a.kind in INTLIKE and b.kind in INTLIKE:
        return True
    if a.kind != b.kind:
        return False
    if a.kind == "array":
        if a.size is not None and b.size is not None and a.size != b.size:
            return False
        return same_type(a.elem, b.elem)
    if a.kind == "struct":
        if list(a.fields) != list(b.fields):
            return False
        return all(same_type(a.fields[k], b.fields[k]) for k in a.fields)
    if a.kind == "scalar":
        return a is b or a.name == b.name
    return True


def assignable(target: Type, src: Type) -> bool:
    """Whether a value of type ``src`` may be stored into ``target``."""
    if target.kind == "error" or src.kind == "error":
        return True
    k = target.kind
    if k in INTLIKE:
        return src.kind in INTLIKE
    if k == "double":
        return src.kind in ("int", "bool", "double", "clock")
    if k == "clock":
        return src.kind in ("int", "bool", "double", "clock")
    if k in ("struct", "array", "scalar"):
        return src.kind == k and same_type(target, src)
    return False


@dataclass
class Symbol:
    name: str
    kind: str  # var type func template process builtin
    type: Type = ERROR
    value: Any = None  # compile-time value of constants
    params: list = field(default_factory=list)  # list[(name, Type, ref)]
    ret: Optional[Type] = None
    line: int = 0
    col: int = 0


class Scope:
    def __init__(self, parent: Optional["Scope"] = None, name: str = ""):
        self.parent = parent
        self.name = name
        self.symbols: dict[str, Symbol] = {}

    def lookup(self, name: str) -> Optional[Symbol]:
        s: Optional[Scope] = self
        while s is not None:
            sym = s.symbols.get(name)
            if sym is not None:
                return sym
            s = s.parent
        return None

    def add(self, sym: Symbol) -> None:
        self.symbols[sym.name] = sym


# -- built-ins -------------------------------------------------------------------

_D1 = """sqrt fabs cos sin tan acos asin atan exp exp2 expm1 log log10 log2 log1p cbrt ceil
floor round trunc sinh cosh tanh asinh acosh atanh logb tgamma lgamma nearbyint rint
random random_poisson random_exponential""".split()
_D2 = """pow fmin fmax atan2 fmod hypot fdim nextafter copysign remainder random_normal
random_arcsine random_beta random_gamma random_weibull""".split()
_D3 = ["fma", "random_tri"]

BUILTIN_FUNCS: dict[str, tuple[Type, list[str]]] = {}
for _n in _D1:
    BUILTIN_FUNCS[_n] = (DOUBLE, ["num"])
for _n in _D2:
    BUILTIN_FUNCS[_n] = (DOUBLE, ["num", "num"])
for _n in _D3:
    BUILTIN_FUNCS[_n] = (DOUBLE, ["num", "num", "num"])
BUILTIN_FUNCS.update({
    "fint": (INT, ["num"]),
    "ilogb": (INT, ["num"]),
    "abs": (INT, ["int"]),
    "ldexp": (DOUBLE, ["num", "int"]),
    "signbit": (BOOL, ["num"]),
    "isfinite": (BOOL, ["num"]),
    "isinf": (BOOL, ["num"]),
    "isnan": (BOOL, ["num"]),
    "isnormal": (BOOL, ["num"]),
})

_INT_CONST = {
    "INT_MAX": 2**31 - 1, "INT_MIN": -(2**31),
    "INT8_MIN": -128, "INT8_MAX": 127, "UINT8_MAX": 255,
    "INT16_MIN": -32768, "INT16_MAX": 32767, "UINT16_MAX": 65535,
    "INT32_MIN": -(2**31), "INT32_MAX": 2**31 - 1,
}
_DOUBLE_CONST = {
    "DBL_MAX": 1.7976931348623157e308, "DBL_MIN": 2.2250738585072014e-308,
    "DBL_EPSILON": 2.220446049250313e-16, "FLT_MAX": 3.4028234663852886e38,
    "FLT_MIN": 1.1754943508222875e-38, "FLT_EPSILON": 1.1920928955078125e-07,
    "M_PI": math.pi, "M_PI_2": math.pi / 2, "M_PI_4": math.pi / 4, "M_1_PI": 1 / math.pi,
    "M_2_PI": 2 / math.pi, "M_2_SQRTPI": 2 / math.sqrt(math.pi), "M_SQRT2": math.sqrt(2),
    "M_SQRT1_2": math.sqrt(0.5), "M_E": math.e, "M_LN2": math.log(2), "M_LN10": math.log(10),
    "M_LOG2E": 1 / math.log(2), "M_LOG10E": 1 / math.log(10),
}
BUILTIN_TYPES = {
    "int8_t": (-128, 127), "uint8_t": (0, 255), "int16_t": (-32768, 32767),
    "uint16_t": (0, 65535), "int32_t": (-(2**31), 2**31 - 1),
}


def builtin_scope() -> Scope:
    s = Scope(None, "built-in")
    for n, v in _INT_CONST.items():
        s.add(Symbol(n, "var", INT.with_(const=True), v))
    for n, v in _DOUBLE_CONST.items():
        s.add(Symbol(n, "var", DOUBLE.with_(const=True), v))
    for n, (lo, hi) in BUILTIN_TYPES.items():
        s.add(Symbol(n, "type", Type("int", lo, hi, name=n)))
    for n, (ret, args) in BUILTIN_FUNCS.items():
        s.add(Symbol(n, "builtin", ret=ret, params=args))
    return s
