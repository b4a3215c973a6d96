"""The UPPAAL query parser: the paper's queries verbatim, the query file, syntax errors with a caret."""
from pathlib import Path

import pytest

from commonupproad.query import QuerySyntaxError, parse_expression, parse_query, parse_query_file
from commonupproad.uppaal.lang import ast as E
from commonupproad.uppaal.lang import formula as A

SHARED = Path(__file__).resolve().parents[2].parent / "shared"

PAPER = [
    "E[] !collide() && !offroad()",
    "strategy safe = control: A[] !collide() && !offroad()",
    "strategy reach = maxE(reward)[<=MAXT]: <> goal()",
    "A[] !collide() && !offroad() under reach",
    "A<> goal() under reach",
    "strategy reachS = maxE(reward)[<=MAXT]: <> goal() under safe",
]


def test_paper_queries_parse():
    q = [parse_query(t) for t in PAPER]
    assert q[0].kind == "verify" and q[0].formula.quantifier == "E" and q[0].formula.operator == "[]"
    assert q[0].formula.body == E.binary("&&", E.unary("!", E.call("collide")), E.unary("!", E.call("offroad")))
    assert q[1].name == "safe" and isinstance(q[1].formula, A.Control)
    assert q[1].formula.formula.quantifier == "A" and q[1].formula.formula.operator == "[]"
    assert q[2].name == "reach" and q[2].formula == A.Optimize(False, E.name("reward"), E.name("MAXT"),
                                                               E.call("goal"))
    assert q[3].under == "reach" and q[3].kind == "verify"
    assert q[4].formula.operator == "<>" and q[4].under == "reach"
    assert q[5].name == "reachS" and q[5].under == "safe" and not q[5].formula.minimize


def test_until_and_spacing_variants():
    q = parse_query("control: A[ !collide() U goal() ]")
    assert q.formula.formula == A.PathFormula("A", "U", E.unary("!", E.call("collide")), E.call("goal"))
    assert parse_query("A [ ] x > 1").formula.operator == "[]"
    assert parse_query("E<> time >= 10 && x == 2").formula.operator == "<>"


def test_expressions_precedence():
    e = parse_expression("a + b * c < 3 || !d && e imply f")
    assert e == E.binary("imply", E.binary("||", E.binary("<", E.binary("+", E.name("a"), E.binary(
        "*", E.name("b"), E.name("c"))), E.num(3)), E.binary("&&", E.unary("!", E.name("d")),
        E.name("e"))), E.name("f"))
    assert parse_expression("dStateEgo.detection.collide") == E.name("dStateEgo.detection.collide")
    assert parse_expression("x[2].y") == E.member(E.index(E.name("x"), E.num(2)), "y")
    assert parse_expression("c ? 1 : 2.5e1") == E.conditional(E.name("c"), E.num(1), E.num(25.0))
    assert parse_expression("not a and b or c") == E.binary("||", E.binary("&&", E.unary("!", E.name("a")),
                                                                          E.name("b")), E.name("c"))


def test_stratego_forms():
    q = parse_query("strategy S = minE(cost) [#<=100] {} -> {d*10.0, -t*10.0} : <> P.Done")
    assert q.formula.steps and q.formula.discrete == () and len(q.formula.continuous) == 2
    e = parse_query("E[<=10;100] (max: CartPole.num_deaths) under StayAlive")
    assert e.kind == "estimate" and e.formula.runs == 100 and e.formula.aggregate == "max" and e.under == "StayAlive"
    assert parse_query("simulate [<=1000; 1] {E, S, Light.EW}").formula.expressions[0] == E.name("E")


def test_optimize_with_observation_simulate_save_load():
    q = parse_query("strategy s = minE(D) [<=MAXTIME] {ctrl.location}->{x, y, v}: <> time>=MAXTIME under safe")
    f = q.formula
    assert f.minimize and f.observation and f.discrete == (E.name("ctrl.location"),) and len(f.continuous) == 3
    s = parse_query("simulate [<=10; 5] {x, y} under s").formula
    assert s == A.Simulate(E.num(10), 5, (E.name("x"), E.name("y")))
    assert parse_query("simulate 3 [<=10] {x}").formula.runs == 3
    assert parse_query('saveStrategy("out/s.json", safe)').formula == A.SaveStrategy("out/s.json", "safe")
    q = parse_query('strategy s = loadStrategy {a}->{x} ("s.json")')
    assert q.name == "s" and q.formula == A.LoadStrategy("s.json", (E.name("a"),), (E.name("x"),))


@pytest.mark.parametrize("text,column,word", [
    ("A[] !collide( && x", 15, "expected"),
    ("control A[] x", 9, "':'"),
    ("A[ x U ]", 8, "expression"),
    ("strategy = control: A[] x", 10, "name"),
    ("maxE(r)[<=10]: goal()", 16, "'<>'"),
    ("A[] x $ y", 7, "unexpected character"),
    ("A[] x y", 7, "end of the query"),
    ("strategy s = A[] x", 1, "define a strategy"),
    ("", 1, "empty"),
])
def test_syntax_errors_point_at_the_column(text, column, word):
    with pytest.raises(QuerySyntaxError) as info:
        parse_query(text)
    err = info.value
    assert err.line == 1 and err.column == column, str(err)
    assert word in str(err)
    assert "\n" not in str(err)  # one line for the CLI
    caret = err.caret().split("\n")
    assert caret[1].index("^") == column - 1


def test_query_file_with_comments_and_line_numbers():
    text = ("// the paper's queries\n" + "\n".join(PAPER[:3]) + "\n\n/* a\n comment */\nA<> goal() under safe\n"
            "simulate [<=10] {x,\n y}\n")
    qf = parse_query_file(text)
    assert [q.line for q in qf.queries] == [2, 3, 4, 8, 9]
    assert qf.queries[3].under == "safe" and len(qf.queries[4].formula.expressions) == 2
    with pytest.raises(QuerySyntaxError) as info:
        parse_query_file(text + "A[] x &&\n")
    assert info.value.line == 11


@pytest.mark.skipif(not SHARED.exists(), reason="../shared is absent")
def test_the_papers_query_file_parses():
    qf = parse_query_file((SHARED / "uppaal/paper-exp1/query_exp1.q").read_text())
    assert [q.kind for q in qf.queries] == ["verify", "control", "optimize"]
    assert qf.queries[2].under == "safe" and qf.queries[2].formula.observation
    assert qf.queries[0].formula.body == E.binary("&&", E.unary("!", E.name("dStateEgo.detection.collide")),
                                                  E.unary("!", E.name("dStateEgo.detection.outside")))


@pytest.mark.skipif(not SHARED.exists(), reason="../shared is absent")
def test_queries_embedded_in_the_shared_models_parse():
    import xml.etree.ElementTree as ET

    count = 0
    from commonupproad.uppaal.lang.lexer import tokenize

    for f in sorted((SHARED / "uppaal").glob("*/*.xml")):
        for formula in ET.parse(f).getroot().iter("formula"):
            text = (formula.text or "").strip()
            if text and len(tokenize(text)) > 1:  # skip comment-only entries
                parse_query(text)
                count += 1
    assert count >= 30


def test_keyword_operators_bind_as_in_uppaal():
    """``not``/``and``/``or``/``imply`` bind looser than their symbols; ``imply`` is left-associative and
    looser than ``||``, and a conditional's condition may be an implication."""
    a, b, c = E.name("a"), E.name("b"), E.name("c")
    assert parse_expression("not a || b") == E.unary("!", E.binary("||", a, b))
    assert parse_expression("!a || b") == E.binary("||", E.unary("!", a), b)
    assert parse_expression("a imply b imply c") == E.binary("imply", E.binary("imply", a, b), c)
    assert parse_expression("a imply b ? 1 : 2") == E.conditional(E.binary("imply", a, b), E.num(1), E.num(2))
    assert parse_expression("- -a") == E.unary("-", E.unary("-", a))


@pytest.mark.parametrize("text,column,word", [
    ("E<> x = 1", 7, "end of the query"),
    ("E<> --x > 0", 5, "side effects"),
    ("E<> (x := 1) > 0", 8, "side effects"),
    ("E<> forall (i : int[0,2]) a[i]", 5, "not supported"),
    ("E<> x' > 0", 6, "not a state property"),
    ("E<> (a | b)", 8, "'|'"),
    ("E< > x", 2, "'[]', '<>'"),
])
def test_declaration_constructs_a_query_cannot_hold(text, column, word):
    with pytest.raises(QuerySyntaxError) as info:
        parse_query(text)
    assert info.value.column == column and word in str(info.value), str(info.value)


def test_the_engine_names_the_line_and_column_of_an_unknown_name():
    from commonupproad.query.expressions import compile_expression
    from commonupproad.query import UnsupportedQuery

    class Game:
        state_labels = ("x", "y")

    q = parse_query_file("E<> x > 1\n\nE<> (x > 1 &&\n   foo > 2)\n").queries[1]
    with pytest.raises(UnsupportedQuery, match=r"^query 4:4: unknown name 'foo'"):
        compile_expression(q.formula.body, Game())
