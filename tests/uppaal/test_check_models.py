"""The UPPAAL checker accepts the real shared models and project-authored ones."""

from __future__ import annotations

import glob
import os

import pytest

from commonupproad.errors import InputError
from model_text import SHARED, edge, nta, template

from commonupproad.uppaal.lang import UppaalModelError, check_model
from commonupproad.uppaal.lang.lexer import tokenize
from commonupproad.uppaal.lang.parser import parse_declarations, parse_expression

SHARED_MODELS = sorted(glob.glob(os.path.join(SHARED, "paper-exp1", "*_generated_lanelet.xml"))
                       + glob.glob(os.path.join(SHARED, "stratego", "*.xml")))


@pytest.mark.skipif(not SHARED_MODELS, reason="shared UPPAAL models not available")
@pytest.mark.parametrize("path", SHARED_MODELS, ids=os.path.basename)
def test_shared_model_has_no_errors(path):
    res = check_model(path)
    assert res.errors == [], [str(d) for d in res.errors[:5]]
    assert res.ok
    res.raise_if_errors()


@pytest.mark.skipif(not SHARED_MODELS, reason="shared UPPAAL models not available")
def test_shared_model_as_text():
    with open(SHARED_MODELS[0], encoding="utf-8") as f:
        assert check_model(f.read()).ok


FEATURES_GLOBAL = """
const int N = 3;
typedef int[0,N-1] id_t;
typedef scalar[2] pid_t;
typedef struct { int a; double d; bool b[2]; } S;
meta int m;
urgent chan u;
chan c[N];
broadcast chan bc;
int arr[N][2] = {{1,2},{3,4},{5,6}};
int byType[id_t];
S s = {1, 2.5, {true, false}};
const double half = 1.0 / 2;
int x = 0, y;
clock t;
hybrid clock h;
double w = 1e-3, v = .5E+2;
int f(int a, int &r, const S &q) {
  int i;
  r += a; r -= 1; r *= 2; r /= 1; r %= 7; r &= 15; r |= 1; r ^= 2; r <<= 1; r >>= 1;
  for (i = 0; i < N; ++i) { r++; --r; }
  for (j : id_t) r = r + j;
  while (r > 100) r--;
  do { r = r + 1; } while (r < 0);
  if (q.b[0] && !q.b[1] || r == 0) return a ? 1 : 2; else { }
  return forall (k : id_t) arr[k][0] > 0 ? sum (k : id_t) arr[k][1] : (exists (k : id_t) k == 1);
}
void g() { s.d = sqrt(fabs(s.d)) + pow(2, 3) + fmin(1, 2.0) + fmax(w, v) + cos(0) + sin(0) + tan(0)
   + atan2(1, 2) + exp(1) + log(2) + round(1.5) + ceil(w) + floor(w) + fint(v) + abs(-3) + M_PI; }
"""


def features_model():
    locs = ('<location id="id0"><name>A</name><label kind="invariant">t &lt;= 5 &amp;&amp; h\' == 2</label>'
            '</location><location id="id1"><name>B</name><urgent/></location>'
            '<location id="id2"><committed/></location><branchpoint id="id3"/>')
    trans = (edge("id0", "id1", "e1", select="i : id_t, p : pid_t", guard="t >= 1 && x != i",
                  synchronisation="c[i]!", assignment="x = f(i, y, s), t = 0, g()")
             + edge("id1", "id3", "e2", synchronisation="bc?")
             + edge("id3", "id2", "e3", probability="2*N")
             + edge("id3", "id0", "e4", probability="1.5")
             + edge("id2", "id0", "e5", synchronisation="u!", assignment="y++"))
    tp = template("P", params="const id_t me, int &shared", decl="int loc = me;", locs=locs, trans=trans)
    tq = template("Q", locs='<location id="q0"><label kind="exponentialrate">1:2</label></location>',
                  init="q0", trans=edge("q0", "q0", "e9", guard="m == 0"))
    system = "P1 = P(0, x);\nP2 = P(1, y);\nsystem P1, P2 < Q;"
    return nta(FEATURES_GLOBAL, tp + tq, system)


def test_project_feature_model_checks_clean():
    res = check_model(features_model())
    assert res.errors == [], [str(d) for d in res.errors]


def test_template_with_bounded_params_may_be_listed_directly():
    xml = nta("typedef int[0,2] id_t;", template("P", params="const id_t i"), "system P;")
    assert check_model(xml).ok


def test_lexer_positions_and_tokens():
    toks = tokenize("x' == 1.5e-3 // c\n/* a\nb */ y <<= 2")
    assert [(t.kind, t.text) for t in toks][:5] == [("id", "x"), ("op", "'"), ("op", "=="),
                                                    ("double", "1.5e-3"), ("id", "y")]
    y = toks[4]
    assert (y.line, y.col) == (3, 6)
    assert toks[5].text == "<<="


def test_parser_precedence():
    e = parse_expression("a || b && c == d + e * f")
    assert e.op == "||" and e.args[1].op == "&&" and e.args[1].args[1].op == "=="
    plus = e.args[1].args[1].args[1]
    assert plus.op == "+" and plus.args[1].op == "*"
    t = parse_expression("a = b ? c : d")
    assert t.kind == "assign" and t.args[1].kind == "ternary"


def test_parser_declarations_and_typedef_names():
    decls, names = parse_declarations("typedef int[0,3] T; T a[2] = {1, 2}; void f(T &x) { x = 0; }")
    assert "T" in names and len(decls) == 3


def test_missing_file_is_an_error():
    res = check_model("/nonexistent/model.xml")
    assert not res.ok
    with pytest.raises(UppaalModelError):
        res.raise_if_errors()


def test_error_type_is_input_error():
    assert issubclass(UppaalModelError, InputError)
