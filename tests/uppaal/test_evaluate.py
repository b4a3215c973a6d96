"""Semantics of the UPPAAL declaration-language evaluator, construct by construct."""
from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from commonupproad.errors import InputError
from commonupproad.uppaal.evaluate import EvaluationError, Evaluator

DECLS = """
typedef struct { int p; int q[2]; } S;
typedef struct { S inner; double w; } Outer;
typedef int[0,3] idx_t;
const int N = 3;
S s1 = {1, {2, 3}};
S s2;
Outer o = {{4, {5, 6}}, 1.5};
int arr[N] = {1, 2, 3};
int grid[2][3] = {{1, 2, 3}, {4, 5, 6}};
int byType[idx_t];
int calls = 0;
int x = 0;
int[0,5] r = 2;
int32_t big = 0;
int8_t small = 0;
bool flag = false;
double d = 0.5;
clock c;
hybrid clock h;
meta int m = 4;
bool side() { calls++; return true; }
void clobber(int a[3]) { a[0] = 9; }
void clobber_ref(int &a[3]) { a[0] = 9; }
void inc(int &v) { v++; }
void inc_elem() { inc(arr[1]); inc(x); }
int inc_local() { int v = 1; inc(v); inc(v); return v; }
int dowhile() { int i = 0, n = 0; do { i++; if (i % 2 == 0) continue; n += i; } while (i < 7); return n; }
int forcont() {
    int i, n = 0;
    for (i = 0; i < 10; i++) { if (i == 3) continue; if (i == 7) break; n += i; }
    return n * 100 + i;
}
int whileloop() { int i = 10, n = 0; while (i > 0) { n += i; i -= 3; } return n * 100 + i; }
int counted() { int i; for (i = 0; i < 20; i++) { } return i; }
int counted_break() { int i; for (i = 0; i < 20; i++) { if (i == 5) break; } return i; }
int unrolled() { int i, n = 0; for (i = 0; i < 3; i++) n = n * 10 + i + 1; return n * 100 + i; }
int nested_break() {
    int i, j, n = 0;
    for (i = 0; i < 4; i++) { for (j = 0; j < 4; j++) { if (j > i) break; n++; } }
    return n;
}
int ranged() { int n = 0; for (k : int[2,5]) n += k; return n; }
int copy_struct() { S a = s1; a.q[0] = 50; return s1.q[0] * 100 + a.q[0]; }
int posts() { int a = 5, b; b = a++; b = b * 10 + ++a; return a * 1000 + b; }
int decs() { int a = 5, b; b = a--; b = b * 10 + --a; return a * 1000 + b; }
int shifts() { int a = 1; a <<= 4; a |= 3; a ^= 1; a >>= 1; a &= 6; return a; }
int compound() { int a = 7; a += 3; a -= 1; a *= 4; a /= 5; a %= 4; return a; }
int quants() {
    return (forall (i : int[0,2]) arr[i] > 0) + 10 * (exists (i : int[0,2]) arr[i] == 3)
           + 100 * (sum (i : int[0,2]) arr[i]);
}
int nested_assign() { int a, b; b = (a = 3) + 2; return a * 10 + b; }
int fact(int n) { return n <= 1 ? 1 : n * fact(n - 1); }
int fib(int n) { if (n < 2) return n; return fib(n - 1) + fib(n - 2); }
double half(int v) { return v / 2.0; }
int idiv(int a, int b) { return a / b; }
int imod(int a, int b) { return a % b; }
void set_r(int v) { r = v; }
int no_return(int v) { if (v > 0) return 1; }
int local_default() { int a; double b; bool c2; int z[2]; return a + z[1] + (c2 ? 1 : 0) + fint(b); }
int shadow() { int v = 1; { int v = 2; x = v; } return v; }
"""


@pytest.fixture(params=[True, False], ids=["optimised", "plain"])
def ev(request) -> Evaluator:
    """Every semantic test runs on the optimised code (inlining, range loops, unrolling) and without."""
    return Evaluator.from_declarations(DECLS, optimise=request.param)


def test_error_type_is_input_error():
    assert issubclass(EvaluationError, InputError)


def test_initialisers_and_get(ev):
    assert ev.get("s1") == {"p": 1, "q": [2, 3]}
    assert ev.get("s2") == {"p": 0, "q": [0, 0]}
    assert ev.get("o") == {"inner": {"p": 4, "q": [5, 6]}, "w": 1.5}
    assert ev.get("o.inner.q[1]") == 6
    assert ev.get("grid") == [[1, 2, 3], [4, 5, 6]] and ev.get("grid[1][2]") == 6
    assert ev.get("byType") == [0, 0, 0, 0]
    assert ev.get("c") == 0.0 and isinstance(ev.get("h"), float)
    assert ev.get("flag") is False and ev.get("m") == 4 and ev.get("N") == 3


def test_set_paths_and_ranges(ev):
    ev.set("o.inner.q[0]", 42)
    assert ev.get("o.inner.q") == [42, 6]
    ev.set("s1", {"p": 7, "q": [8, 9]})
    assert ev.eval("s1.p + s1.q[1]") == 16
    ev.set("d", 2)
    assert ev.get("d") == 2.0 and isinstance(ev.get("d"), float)
    with pytest.raises(EvaluationError, match=r"out of range \[0,5\]"):
        ev.set("r", 6)
    with pytest.raises(EvaluationError, match="constant"):
        ev.set("N", 4)
    with pytest.raises(EvaluationError, match="out of range"):
        ev.set("arr[3]", 1)
    with pytest.raises(EvaluationError, match="no variable"):
        ev.set("nothing", 1)
    with pytest.raises(EvaluationError, match="integer"):
        ev.set("x", 1.5)


def test_c_integer_division_and_modulo(ev):
    for a, b in [(7, 2), (-7, 2), (7, -2), (-7, -2), (0, 5), (5, 7)]:
        q = int(a / b)
        assert ev.call("idiv", a, b) == q
        assert ev.call("imod", a, b) == a - b * q
    assert ev.eval("-7 / 2") == -3 and ev.eval("-7 % 2") == -1 and ev.eval("7 % -2") == 1
    with pytest.raises(EvaluationError, match="division by zero"):
        ev.call("idiv", 1, 0)
    with pytest.raises(EvaluationError, match="modulo by zero"):
        ev.eval("5 % (x - x)")


def test_int_ranges_default_and_overflow(ev):
    # plain int is int[-32768,32767] in UPPAAL; int32_t is 32 bits; int8_t 8 bits
    ev.set("x", 32767)
    with pytest.raises(EvaluationError, match=r"^1:3: value 32768 out of range \[-32768,32767\]"):
        ev.eval("x = x + 1")
    assert ev.eval("big = 2147483647") == 2147483647
    with pytest.raises(EvaluationError, match="out of range"):
        ev.eval("small = 128")
    with pytest.raises(EvaluationError, match="integer overflow"):
        ev.eval("big + 1 > 0")  # observed 32-bit overflow is an error (UPPAAL would wrap)
    # exact modulo 2**32: an intermediate overflow that comes back in range agrees with 32-bit arithmetic
    assert ev.eval("big * 2 - big") == 2147483647
    with pytest.raises(EvaluationError, match="does not fit in 32 bits"):
        ev.eval("2147483648")


def test_return_values_are_not_variables():
    ev = Evaluator.from_declarations("int big() { return 40000; } bool truth() { return 5; } int x; int8_t s;"
                                     "void store() { x = big(); } int16_t twice(int16_t v) { return v * 2; }")
    assert ev.call("big") == 40000 and ev.call("truth") is True and ev.call("twice", 30000) == 60000
    assert ev.eval("big() / 2") == 20000
    with pytest.raises(EvaluationError, match=r"value 40000 out of range \[-32768,32767\]"):
        ev.call("store")
    with pytest.raises(EvaluationError, match=r"out of range \[-32768,32767\]"):
        ev.call("twice", 40000)  # a parameter is a variable


def test_range_error_reports_source_position(ev):
    with pytest.raises(EvaluationError) as info:
        ev.call("set_r", 9)
    e = info.value
    text = DECLS.splitlines()
    line = 1 + next(i for i, t in enumerate(text) if t.startswith("void set_r"))
    assert (e.line, e.col) == (line, text[line - 1].index("r = v") + 3)
    assert str(e).startswith(f"{e.line}:{e.col}: value 9 out of range [0,5]")


def test_bool_semantics(ev):
    assert ev.eval("flag = 1") is True
    with pytest.raises(EvaluationError, match=r"out of range \[0,1\]"):
        ev.eval("flag = 2")
    assert ev.eval("5 == true") is False and ev.eval("1 == true") is True
    assert ev.eval("!0") is True and ev.eval("3 && 4") is True
    assert ev.eval("x = true") == 1 and type(ev.get("x")) is int
    assert ev.eval("true + true") == 2


def test_doubles_ieee_and_builtins(ev):
    assert ev.eval("1 / 2") == 0 and ev.eval("1 / 2.0") == 0.5 and ev.call("half", 3) == 1.5
    assert ev.eval("1.0 / 0") == math.inf and ev.eval("-1.0 / 0") == -math.inf
    assert math.isnan(ev.eval("0.0 / 0")) and math.isnan(ev.eval("sqrt(-1.0)"))
    assert ev.eval("log(0.0)") == -math.inf and ev.eval("exp(1000.0)") == math.inf
    assert ev.eval("fint(-2.7)") == -2 and ev.eval("fint(2.7)") == 2
    assert ev.eval("round(2.5)") == 3.0 and ev.eval("round(-2.5)") == -3.0
    assert ev.eval("round(0.49999999999999994)") == 0.0
    assert ev.eval("floor(-2.5)") == -3.0 and isinstance(ev.eval("floor(2.5)"), float) and ev.eval("ceil(2.1)") == 3.0
    assert ev.eval("fmod(-7.5, 2)") == -1.5 and ev.eval("fabs(-2)") == 2.0 and ev.eval("abs(-3)") == 3
    assert ev.eval("fmin(1, 2.5)") == 1.0 and ev.eval("fmax(1, 2.5)") == 2.5
    assert ev.eval("pow(2, 10)") == 1024.0 and ev.eval("hypot(3, 4)") == 5.0
    assert ev.eval("atan2(1, 1)") == pytest.approx(math.pi / 4) and ev.eval("ldexp(1.5, 3)") == 12.0
    for fn in ("sin", "cos", "tan", "asin", "acos", "atan", "sinh", "cosh", "tanh", "exp", "sqrt"):
        assert ev.eval(f"{fn}(0.5)") == pytest.approx(getattr(math, fn)(0.5))
    assert ev.eval("M_PI") == math.pi and ev.eval("INT_MAX") == 2 ** 31 - 1
    assert ev.eval("min(3, 4) + max(3, 4)") == 7
    with pytest.raises(EvaluationError, match="fint"):
        ev.eval("fint(1e10)")
    with pytest.raises(EvaluationError, match="random"):
        ev.eval("random(1.0)")
    with pytest.raises(EvaluationError, match="cannot assign double to 'x' of type int"):
        ev.eval("x = 1.5")  # the checker's type error


def test_short_circuit(ev):
    assert ev.eval("false && side()") is False and ev.get("calls") == 0
    assert ev.eval("true || side()") is True and ev.get("calls") == 0
    assert ev.eval("true && side()") is True and ev.get("calls") == 1
    assert ev.eval("x > 0 ? side() : false") is False and ev.get("calls") == 1


def test_reference_and_value_parameters(ev):
    ev.eval("clobber(arr)")
    assert ev.get("arr") == [1, 2, 3]  # value parameter: a copy
    ev.call("clobber_ref", "arr")
    assert ev.get("arr") == [9, 2, 3]
    ev.call("inc_elem")
    assert ev.get("arr") == [9, 3, 3] and ev.get("x") == 1
    assert ev.call("inc_local") == 3
    ev.call("inc", "x")
    assert ev.get("x") == 2
    with pytest.raises(EvaluationError, match="given int\\[0,5\\]"):
        Evaluator.from_declarations("int[0,5] r; void inc(int &v) { v++; } void f() { inc(r); }")


def test_copy_semantics_of_aggregates(ev):
    assert ev.call("copy_struct") == 250
    ev.eval("s2 = s1")
    ev.eval("s2.q[0] = 77")
    assert ev.get("s1.q[0]") == 2 and ev.get("s2.q[0]") == 77


def test_loops_and_control_flow(ev):
    assert ev.call("dowhile") == 1 + 3 + 5 + 7
    assert ev.call("forcont") == (0 + 1 + 2 + 4 + 5 + 6) * 100 + 7
    assert ev.call("whileloop") == (10 + 7 + 4 + 1) * 100 - 2
    assert ev.call("counted") == 20 and ev.call("counted_break") == 5
    assert ev.call("unrolled") == 12303
    assert ev.call("nested_break") == 1 + 2 + 3 + 4
    assert ev.call("ranged") == 2 + 3 + 4 + 5


def test_operators(ev):
    assert ev.call("posts") == 7 * 1000 + 57
    assert ev.call("decs") == 3 * 1000 + 53
    assert ev.call("shifts") == ((((1 << 4) | 3) ^ 1) >> 1) & 6
    assert ev.call("compound") == (((7 + 3 - 1) * 4) // 5) % 4
    assert ev.call("quants") == 1 + 10 + 600
    assert ev.call("nested_assign") == 35
    assert ev.eval("~5") == -6 and ev.eval("3 ^ 5") == 6 and ev.eval("(1, 2, 3)") == 3
    assert ev.eval("true imply false") is False
    with pytest.raises(EvaluationError, match="shift count"):
        ev.eval("1 << 40")


def test_recursion_and_functions(ev):
    assert ev.call("fact", 7) == 5040 and ev.call("fib", 15) == 610
    with pytest.raises(EvaluationError, match="without returning"):
        ev.call("no_return", 0)
    with pytest.raises(EvaluationError, match="recursion too deep"):
        Evaluator.from_declarations("int f(int n) { return f(n + 1); }").call("f", 0)
    assert ev.call("local_default") == 0
    assert ev.call("shadow") == 1 and ev.get("x") == 2


def test_bounds_errors_with_position(ev):
    with pytest.raises(EvaluationError, match=r"^1:4: array index 3 out of range \[0,2\]"):
        ev.eval("arr[3]")
    with pytest.raises(EvaluationError, match=r"array index -1 out of range"):
        ev.eval("arr[x - 1]")


def test_dead_code_is_not_an_error():
    ev = Evaluator.from_declarations(
        "int[0,5] r; int a[2]; int f(bool go) { if (go) { r = 9; return a[2]; } return 1; }")
    assert ev.call("f", False) == 1
    with pytest.raises(EvaluationError, match=r"^1:\d+: value 9 out of range \[0,5\]"):
        ev.call("f", True)


def test_compile_time_errors():
    cases = {
        "const int K = 1; void f() { K = 2; }": "1:29: assignment to constant 'K'",
        "int a[2] = {1, 2, 3};": "too many initialisers for 'a'",
        "int[0,3] v = 4;": r"value 4 out of range \[0,3\]",
        "typedef scalar[3] s_t; s_t v;": "scalar sets",
        "int f() { return g(); }": "call of undeclared function 'g'",
        "void f() { break; }": "'break' outside a loop",
        "int v = ;": "syntax error",
        "const int C;": "has no initialiser",
        "double q = 1.0 % 2;": "operands of '%' must be integers",
    }
    for text, message in cases.items():
        with pytest.raises(EvaluationError, match=message):
            Evaluator.from_declarations(text)


def test_snapshot_restore_and_copy(ev):
    snap = ev.snapshot()
    ev.set("x", 5)
    ev.set("arr[0]", 7)
    twin = ev.copy()
    ev.restore(snap)
    assert ev.get("x") == 0 and ev.get("arr") == [1, 2, 3]
    assert twin.get("x") == 5 and twin.get("arr")[0] == 7
    ev.set("arr[1]", 8)
    assert twin.get("arr")[1] == 2


def test_template_binding():
    xml = """<nta><declaration>int g = 1; const int K = 4; int shared[2];</declaration>
    <template><name>P</name><parameter>const int id, int &amp;ref, int[0,9] start</parameter>
    <declaration>int local = id * 10 + start; int peek() { return local + g + ref; } void poke() { ref = id; }
    </declaration><location id="a"/><init ref="a"/></template>
    <system>int extra = K + 1; p1 = P(2, g, 3); system p1;</system></nta>"""
    ev = Evaluator.from_model(xml, template="P", params={"id": 2, "ref": "g", "start": "K + 1"})
    assert ev.get("local") == 25 and ev.call("peek") == 27
    ev.call("poke")
    assert ev.get("g") == 2
    ev2 = Evaluator.from_model(xml, process="p1")
    assert ev2.get("local") == 23 and ev2.get("extra") == 5
    with pytest.raises(EvaluationError, match="no value for the parameter"):
        Evaluator.from_model(xml, template="P", params={"id": 1})
    with pytest.raises(EvaluationError, match="out of range"):
        Evaluator.from_model(xml, template="P", params={"id": 1, "ref": "g", "start": 10})
    with pytest.raises(EvaluationError, match="non-constant global variable of type int"):
        Evaluator.from_model(xml, template="P", params={"id": 1, "ref": "K", "start": 1})


def test_inlined_calls_keep_c_argument_order():
    text = """int g = 1; int f(int a) { return g * 10 + a; } int h() { g = 5; return 2; }
    int t1() { return f(g++); } int t2() { return f(h()); } int t3() { return f(3) + f(g); }"""
    for optimise in (True, False):
        ev = Evaluator.from_declarations(text, optimise=optimise)
        assert ev.call("t1") == 21 and ev.get("g") == 2
        ev.set("g", 1)
        assert ev.call("t2") == 52
        ev.set("g", 1)
        assert ev.call("t3") == 13 + 11


I32 = st.integers(-(2 ** 31), 2 ** 31 - 1)
INT32_EV = Evaluator.from_declarations("int32_t a, b;")


def _c_div(a: int, b: int) -> int:
    q = abs(a) // abs(b)
    return q if (a < 0) == (b < 0) else -q


@settings(max_examples=300, deadline=None)
@given(I32, I32)
def test_int32_arithmetic_matches_c(a, b):
    """32-bit integer operators against a reference of C semantics (overflow: an error, never a wrong value)."""
    ev = INT32_EV
    ev.set("a", a)
    ev.set("b", b)
    fits = lambda v: -(2 ** 31) <= v < 2 ** 31  # noqa: E731
    ref = {"a + b": a + b, "a - b": a - b, "a * b": a * b, "a & b": a & b, "a | b": a | b, "a ^ b": a ^ b,
           "-a": -a, "~a": ~a, "a >> (b & 31)": a >> (b & 31), "a < b": a < b, "a == b": a == b}
    if b != 0:
        ref["a / b"] = _c_div(a, b)
        ref["a % b"] = a - b * _c_div(a, b)
    for text, want in ref.items():
        if isinstance(want, bool) or fits(want):
            assert ev.eval(text) == want, text
        else:
            with pytest.raises(EvaluationError, match="overflow"):
                ev.eval(text)
    assert ev.eval("a * 1.0") == float(a) and ev.eval("a / 2.0") == a / 2.0


_SQ = Evaluator.from_declarations("int32_t n = 0; double y = 0.0;\n"
                                  "double sq() { return pow(n, 2); }\n"
                                  "double sqd() { return pow(n, 2.0) / 3; }\n"
                                  "double root() { return sqrt(y); }\n")


def _same_double(a, b) -> bool:
    return (math.isnan(a) and math.isnan(b)) or (a == b and math.copysign(1.0, a) == math.copysign(1.0, b))


@settings(max_examples=300, deadline=None)
@given(st.one_of(st.integers(-2 ** 31, 2 ** 31 - 1), st.integers(-2 ** 26 - 3, 2 ** 26 + 3),
                 st.sampled_from([0, 1, -1, 2 ** 26, -2 ** 26, 2 ** 26 + 1, -2 ** 26 - 1, 2 ** 31 - 1, -2 ** 31])))
def test_integer_square_is_the_library_pow(n):
    """``pow(n, 2)`` of an int is computed as ``n * n`` where that is exact: the same double as pow's."""
    _SQ.set("n", n)
    got = _SQ.call("sq")
    assert type(got) is float and got == math.pow(n, 2.0)
    assert type(_SQ.call("sqd")) is float and _SQ.call("sqd") == math.pow(n, 2.0) / 3


@settings(max_examples=300, deadline=None)
@given(st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                 st.sampled_from([0.0, -0.0, -1.0, math.inf, -math.inf, math.nan, 5e-324, -5e-324])))
def test_inline_sqrt_is_the_builtin(y):
    from commonupproad.uppaal.evaluate.runtime import f_sqrt

    _SQ.set("y", y)
    assert _same_double(_SQ.call("root"), f_sqrt(y))
