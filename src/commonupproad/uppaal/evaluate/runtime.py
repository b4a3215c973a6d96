"""Run-time helpers of compiled UPPAAL code: C integer arithmetic, IEEE built-ins, checked errors.

Every helper a generated function calls lives here and is put into the generated code's namespace.
Integers are Python ints kept within int32; doubles are Python floats with C/IEEE results (no
Python exceptions for domain or pole errors: ``sqrt(-1)`` is NaN, ``1.0 / 0.0`` is inf).
"""
from __future__ import annotations

import math
from marshal import dumps as _marshal_dumps, loads as _marshal_loads
from fractions import Fraction

from ...errors import InputError

INT32_MIN = -(2 ** 31)
INT32_MAX = 2 ** 31 - 1
INF = math.inf
NAN = math.nan


class EvaluationError(InputError):
    """A declaration cannot be evaluated; ``line``/``col`` locate the construct in its source text."""

    def __init__(self, message: str, line: int = 0, col: int = 0):
        self.message = message
        self.line = line
        self.col = col
        super().__init__(f"{line}:{col}: {message}" if line else message)


def _pos(pos: str) -> tuple[int, int]:
    a, b = pos.split(":")
    return int(a), int(b)


def fail(message: str, pos: str = "0:0"):
    line, col = _pos(pos)
    raise EvaluationError(message, line, col)


# ------------------------------------------------------------------------------ integers
def i32(v: int, pos: str) -> int:
    """An exact integer result that must fit UPPAAL's 32-bit ``int``."""
    if INT32_MIN <= v <= INT32_MAX:
        return v
    fail(f"integer overflow: {v} does not fit in 32 bits", pos)


def range_error(v, lo: int, hi: int, pos: str):
    fail(f"value {v} out of range [{lo},{hi}]", pos)


def to_bool(v: int, pos: str) -> bool:
    if v == 0 or v == 1:
        return bool(v)
    fail(f"value {v} out of range [0,1] of bool", pos)


def idiv(a: int, b: int, pos: str) -> int:
    """C division: truncates toward zero."""
    if b == 0:
        fail("division by zero", pos)
    q = abs(a) // abs(b)
    q = q if (a < 0) == (b < 0) else -q
    if q > INT32_MAX:
        fail(f"integer overflow: {a} / {b}", pos)
    return q


def imod(a: int, b: int, pos: str) -> int:
    """C remainder: the sign of the dividend."""
    if b == 0:
        fail("modulo by zero", pos)
    r = abs(a) % abs(b)
    return -r if a < 0 else r


def shl(a: int, b: int, pos: str) -> int:
    if not 0 <= b < 32:
        fail(f"shift count {b} out of range [0,31]", pos)
    return i32(a << b, pos)


def shr(a: int, b: int, pos: str) -> int:
    if not 0 <= b < 32:
        fail(f"shift count {b} out of range [0,31]", pos)
    return a >> b


def index_error(i: int, n: int, pos: str):
    fail(f"array index {i} out of range [0,{n - 1}]", pos)


def no_return(name: str, pos: str):
    fail(f"function '{name}' ended without returning a value", pos)


# ------------------------------------------------------------------------------ doubles
def fdiv(a, b):
    """IEEE division (inf or NaN for a zero divisor)."""
    try:
        return a / b
    except ZeroDivisionError:
        if a != a or a == 0:
            return NAN
        return math.copysign(INF, a) * math.copysign(1.0, b)


def _ieee1(fn, pole=None):
    def wrapped(x):
        try:
            return fn(x)
        except OverflowError:
            return INF
        except ValueError:
            if pole is not None and x == 0:
                return pole
            return NAN
    wrapped.__name__ = fn.__name__
    return wrapped


def _log_like(fn):
    return _ieee1(fn, -INF)


def _poles(fn, poles):
    """``fn`` with C results at its pole errors (``poles(x)`` gives the value, None for NaN)."""
    def wrapped(x):
        try:
            return fn(x)
        except OverflowError:
            return INF
        except ValueError:
            v = poles(x)
            return NAN if v is None else v
    wrapped.__name__ = fn.__name__
    return wrapped


def f_sqrt(x):
    return math.sqrt(x) if x >= 0 else (x if x != x else NAN)


def f_pow(x, y):
    try:
        return math.pow(x, y)
    except OverflowError:
        odd = float(y).is_integer() and abs(y) < 2 ** 53 and int(y) % 2 == 1
        return -INF if (x < 0 and odd) else INF
    except ValueError:
        if x == 0 and y < 0:
            odd = float(y).is_integer() and int(y) % 2 == 1
            return math.copysign(INF, x) if odd else INF
        return NAN


def f_exp(x):
    try:
        return math.exp(x)
    except OverflowError:
        return INF


def f_round(x):
    """C ``round``: half away from zero."""
    if x != x or x in (INF, -INF):
        return x
    a = abs(x)
    r = math.floor(a)
    if a - r >= 0.5:
        r += 1
    return math.copysign(float(r), x)


def f_floor(x):
    return x if (x != x or x in (INF, -INF)) else float(math.floor(x))


def f_ceil(x):
    return x if (x != x or x in (INF, -INF)) else float(math.ceil(x))


def f_trunc(x):
    return x if (x != x or x in (INF, -INF)) else math.copysign(float(math.trunc(x)), x)


def f_rint(x):
    """Round half to even (the default floating-point rounding mode)."""
    return x if (x != x or x in (INF, -INF)) else math.copysign(float(round(x)), x)


def f_fmod(x, y):
    try:
        return math.fmod(x, y)
    except ValueError:
        return NAN


def f_fmin(x, y):
    if x != x:
        return y
    if y != y:
        return x
    return y if y < x else x


def f_fmax(x, y):
    if x != x:
        return y
    if y != y:
        return x
    return y if y > x else x


def f_fdim(x, y):
    if x != x or y != y:
        return NAN
    return x - y if x > y else 0.0


def f_hypot(x, y):
    return math.hypot(x, y)


def f_ldexp(x, n):
    try:
        return math.ldexp(x, n)
    except OverflowError:
        return math.copysign(INF, x)


def f_remainder(x, y):
    try:
        return math.remainder(x, y)
    except ValueError:
        return NAN


def f_fma(x, y, z):
    if all(math.isfinite(v) for v in (x, y, z)):
        return float(Fraction(x) * Fraction(y) + Fraction(z))
    return x * y + z


def f_cbrt(x):
    return math.copysign(abs(x) ** (1.0 / 3.0), x) if math.isfinite(x) else x


def f_logb(x):
    if x == 0:
        return -INF
    if not math.isfinite(x):
        return abs(x)
    return float(math.frexp(x)[1] - 1)


def f_ilogb(x, pos: str = "0:0") -> int:
    if x == 0 or not math.isfinite(x):
        fail(f"ilogb of {x}", pos)
    return math.frexp(x)[1] - 1


def f_fint(x, pos: str) -> int:
    """``fint``: a double truncated toward zero to an int (an error when it does not fit)."""
    if x != x or x in (INF, -INF):
        fail(f"fint of {x}", pos)
    v = int(x)
    if INT32_MIN <= v <= INT32_MAX:
        return v
    fail(f"integer overflow: fint({x!r})", pos)


def f_abs(a: int, pos: str) -> int:
    return i32(abs(a), pos)


def f_isnormal(x) -> bool:
    return math.isfinite(x) and x != 0 and abs(x) >= 2.2250738585072014e-308


def f_signbit(x) -> bool:
    return math.copysign(1.0, x) < 0


#: name -> (return kind, argument kinds, helper, takes the position) ; kinds: d double, i int, b bool, n number
BUILTINS: dict = {
    "sqrt": ("d", "d", f_sqrt, False), "fabs": ("d", "d", math.fabs, False),
    "cos": ("d", "d", _ieee1(math.cos), False), "sin": ("d", "d", _ieee1(math.sin), False),
    "tan": ("d", "d", _ieee1(math.tan), False), "acos": ("d", "d", _ieee1(math.acos), False),
    "asin": ("d", "d", _ieee1(math.asin), False), "atan": ("d", "d", math.atan, False),
    "exp": ("d", "d", f_exp, False), "exp2": ("d", "d", _ieee1(lambda v: 2.0 ** v), False),
    "expm1": ("d", "d", _ieee1(math.expm1), False),
    "log": ("d", "d", _log_like(math.log), False), "log10": ("d", "d", _log_like(math.log10), False),
    "log2": ("d", "d", _log_like(math.log2), False),
    "log1p": ("d", "d", _poles(math.log1p, lambda x: -INF if x == -1 else None), False),
    "cbrt": ("d", "d", f_cbrt, False), "ceil": ("d", "d", f_ceil, False), "floor": ("d", "d", f_floor, False),
    "round": ("d", "d", f_round, False), "trunc": ("d", "d", f_trunc, False),
    "nearbyint": ("d", "d", f_rint, False), "rint": ("d", "d", f_rint, False),
    "sinh": ("d", "d", _ieee1(math.sinh), False), "cosh": ("d", "d", _ieee1(math.cosh), False),
    "tanh": ("d", "d", math.tanh, False), "asinh": ("d", "d", math.asinh, False),
    "acosh": ("d", "d", _ieee1(math.acosh), False),
    "atanh": ("d", "d", _poles(math.atanh, lambda x: math.copysign(INF, x) if abs(x) == 1 else None), False),
    "tgamma": ("d", "d", _poles(math.gamma, lambda x: math.copysign(INF, x) if x == 0 else None), False),
    "lgamma": ("d", "d", _poles(math.lgamma, lambda x: INF if x == int(x) else None), False),
    "logb": ("d", "d", f_logb, False),
    "pow": ("d", "dd", f_pow, False), "fmin": ("d", "dd", f_fmin, False), "fmax": ("d", "dd", f_fmax, False),
    "atan2": ("d", "dd", math.atan2, False), "fmod": ("d", "dd", f_fmod, False),
    "hypot": ("d", "dd", f_hypot, False), "fdim": ("d", "dd", f_fdim, False),
    "nextafter": ("d", "dd", math.nextafter, False), "copysign": ("d", "dd", math.copysign, False),
    "remainder": ("d", "dd", f_remainder, False), "fma": ("d", "ddd", f_fma, False),
    "ldexp": ("d", "di", f_ldexp, False),
    "fint": ("i", "d", f_fint, True), "ilogb": ("i", "d", f_ilogb, True), "abs": ("i", "i", f_abs, True),
    "signbit": ("b", "d", f_signbit, False), "isfinite": ("b", "d", math.isfinite, False),
    "isinf": ("b", "d", math.isinf, False), "isnan": ("b", "d", math.isnan, False),
    "isnormal": ("b", "d", f_isnormal, False),
}

#: random number built-ins: stochastic, so the evaluator rejects them
RANDOM = frozenset(["random", "random_poisson", "random_exponential", "random_normal", "random_arcsine",
                    "random_beta", "random_gamma", "random_weibull", "random_tri"])


def copy_value(v):
    """Deep copy of an aggregate (nested lists of ints, bools and doubles); scalars are immutable.
    A marshal round trip (format 2: no shared references, so every sub-list is a fresh list) copies
    such a tree in C, faster than a recursive comprehension; anything marshal refuses is copied
    by the recursion."""
    if type(v) is list:
        try:
            return _marshal_loads(_marshal_dumps(v, 2))
        except ValueError:
            return [copy_value(x) if type(x) is list else x for x in v]
    return v


def runtime_namespace() -> dict:
    """The names every generated module sees."""
    ns = {
        "_i32": i32, "_rerr": range_error, "_tobool": to_bool, "_idiv": idiv, "_imod": imod, "_shl": shl,
        "_shr": shr, "_ixerr": index_error, "_noret": no_return, "_fdiv": fdiv, "_copy": copy_value,
        "_INF": INF, "_NAN": NAN, "_fail": fail, "_msqrt": math.sqrt,
    }
    for name, (_, _, fn, _) in BUILTINS.items():
        ns["b_" + name] = fn
    ns["_set"] = set_item
    ns["_aset"] = set_all
    return ns


def set_item(container, key, value):
    """``container[key] = value`` as an expression (nested assignments)."""
    container[key] = value
    return value


def set_all(target: list, value: list) -> list:
    """In-place whole assignment of an aggregate (keeps references to it valid)."""
    target[:] = value
    return target

