"""The checker types the one syntax tree once: every expression of a checked model carries its type."""
from __future__ import annotations

import glob
import os

import pytest

from model_text import SHARED, edge, nta, perturbed_paper_model, template

from commonupproad.scenario.demos import DEMOS
from commonupproad.scenario.loader import load_task
from commonupproad.game import GameModel
from commonupproad.uppaal.export import export_uppaal
from commonupproad.uppaal.lang import check_model
from commonupproad.uppaal.lang.ast import Expr, iter_exprs
from commonupproad.uppaal.lang.types import Type

PAPER_MODELS = sorted(glob.glob(os.path.join(SHARED, "paper-exp1", "*_generated_lanelet.xml")))


def _all_typed(path_or_text) -> int:
    res = check_model(path_or_text)
    assert res.ok, [str(d) for d in res.errors[:3]]
    exprs = list(res.model.exprs())
    untyped = [e for e in exprs if not isinstance(e.type, Type)]
    assert not untyped, [(e.kind, e.line, e.col) for e in untyped[:5]]
    return len(exprs)


@pytest.mark.skipif(not PAPER_MODELS, reason="../shared is absent")
@pytest.mark.parametrize("path", PAPER_MODELS, ids=os.path.basename)
def test_every_expression_of_a_paper_model_is_typed(path):
    assert _all_typed(path) > 1000


@pytest.mark.skipif(not PAPER_MODELS, reason="../shared is absent")
def test_every_expression_of_a_perturbed_paper_model_is_typed():
    with open(PAPER_MODELS[0], encoding="utf-8") as f:
        text = f.read()
    assert _all_typed(perturbed_paper_model(text, seed=7)) > 1000


@pytest.mark.parametrize("demo, preset", [("overtake", "unicycle"), ("tjunction", "default"),
                                          ("overtake", "paper")])
def test_every_expression_of_our_export_is_typed(tmp_path, demo, preset):
    game = GameModel.from_task(load_task(DEMOS[demo].write(tmp_path)), preset, horizon=2)
    export_uppaal(game, tmp_path / "m.xml")
    assert _all_typed(tmp_path / "m.xml") > 100


def _types_of(decl: str, labels_guard: str = "", update: str = ""):
    """The check of a one-template model with ``decl`` and one edge with the guard and update."""
    tr = edge(guard=labels_guard, assignment=update)
    res = check_model(nta(decl, template("P", trans=tr), "system P;"))
    assert res.ok, [str(d) for d in res.errors[:3]]
    return res


def test_types_are_the_checkers():
    res = _types_of("typedef struct { int[0,5] a; double d[2]; } S;\n"
                    "S s; clock x; int n = 2;\n"
                    "double f(int k) { return s.d[k] * 2; }\n"
                    "bool g() { return n > 1.5; }",
                    labels_guard="x >= n && f(1) > 0.5", update="s.a = n + 1, n++")
    by_kind: dict = {}
    for e in res.model.exprs():
        by_kind.setdefault(e.kind, []).append(e)
    ret = next(e for e in by_kind["binary"] if e.op == "*")
    assert ret.type.kind == "double"  # double * int
    member = next(e for e in by_kind["member"] if e.value == "d")
    assert member.type.kind == "array" and member.type.size == 2 and member.type.elem.kind == "double"
    field_a = next(e for e in by_kind["member"] if e.value == "a")
    assert (field_a.type.kind, field_a.type.lo, field_a.type.hi) == ("int", 0, 5)
    call = next(e for e in by_kind["call"] if e.value == "f")
    assert call.type.kind == "double"  # the function's return type
    x = next(e for e in by_kind["id"] if e.value == "x")
    assert x.type.kind == "clock"
    assert all(e.type.kind == "bool" for e in by_kind["binary"] if e.op in (">", ">=", "&&"))
    assign = by_kind["assign"][0]
    assert (assign.type.kind, assign.type.lo, assign.type.hi) == ("int", 0, 5)


def test_iter_exprs_reaches_nested_trees():
    res = check_model(nta("int a[3] = {1, 2, 3}; int h(int[0,2] i) { for (j : int[0,1]) a[j] += i; "
                          "return forall (k : int[0,2]) a[k] > 0; }", template("P"), "system P;"))
    assert res.ok
    kinds = {e.kind for e in res.model.exprs()}
    assert {"initlist", "index", "assign", "quant", "int"} <= kinds
    assert all(isinstance(e.type, Type) for e in res.model.exprs())
    initlist = next(e for e in res.model.exprs() if e.kind == "initlist")
    assert initlist.type.kind == "array" and initlist.type.size == 3


def test_a_parsed_tree_is_untyped_until_checked():
    from commonupproad.uppaal.lang.parser import parse_expression
    e = parse_expression("a + 1")
    assert all(x.type is None for x in iter_exprs(e)) and isinstance(e, Expr)


# ------------------------------------------------------------------ state properties of queries
def _model():
    locs = '<location id="id0"><name>Idle</name></location><location id="id1"><name>Done</name></location>'
    res = check_model(nta("int x = 2; clock c; typedef struct { bool hit; double d; } R; R r;",
                          template("P", decl="int[0,3] k;", locs=locs), "Car = P();\nsystem Car;"))
    assert res.ok, [str(d) for d in res.errors]
    return res.model


def _body(text: str, line: int = 1):
    from commonupproad.uppaal.lang.query import parse_query
    return parse_query(text, line).formula.body


def test_a_query_property_is_typed_in_the_models_scope():
    from commonupproad.uppaal.lang import check_property
    model = _model()
    e = _body("E<> x > 1.5")
    assert check_property(model, e) == []
    assert e.type.kind == "bool"
    assert e.args[0].type.kind == "int" and e.args[1].type.kind == "double"  # an int compared as a double
    e = _body("A[] Car.Done imply Car.k + x * 2.0 >= r.d && !r.hit && c <= 3")
    assert check_property(model, e) == []
    kinds = {(x.kind, x.value if x.kind in ("id", "member") else x.op): x.type.kind for x in iter_exprs(e)}
    assert kinds[("member", "Done")] == "bool" and kinds[("member", "k")] == "int"
    assert kinds[("binary", "*")] == "double" and kinds[("binary", "+")] == "double"
    assert kinds[("member", "d")] == "double" and kinds[("id", "c")] == "clock"
    assert all(isinstance(x.type, Type) for x in iter_exprs(e))


@pytest.mark.parametrize("text, line, col, word", [
    ("E<> banana > 1", 4, 5, "undeclared identifier 'banana'"),
    ("E<> x > 1 &&\n Car.Nowhere", 5, 6, "no location or variable 'Nowhere'"),
    ("A[] r > 1", 4, 7, "invalid operands"),
    ("E<> Car", 4, 5, "process 'Car' used as a value"),
])
def test_a_query_property_that_does_not_type_is_one_line_at_line_col(text, line, col, word):
    from commonupproad.uppaal.lang import check_property
    diags = check_property(_model(), _body(text, line=4))
    assert diags, text
    d = diags[0]
    assert (d.line, d.column) == (line, col) and word in d.message and "\n" not in str(d), str(d)


@pytest.mark.skipif(not PAPER_MODELS, reason="../shared is absent")
def test_the_papers_queries_type_in_the_papers_models():
    from commonupproad.uppaal.lang import check_property
    from commonupproad.uppaal.lang.query import parse_query_file
    qf = parse_query_file(open(os.path.join(SHARED, "paper-exp1", "query_exp1.q"), encoding="utf-8").read())
    with open(PAPER_MODELS[-1], encoding="utf-8") as f:
        text = f.read()
    for source in (PAPER_MODELS[-1], perturbed_paper_model(text, seed=3)):
        model = check_model(source).model
        props = [qf.queries[0].formula.body, qf.queries[1].formula.formula.body, qf.queries[2].formula.goal]
        for e in props:
            assert check_property(model, e) == []
            assert all(isinstance(x.type, Type) for x in iter_exprs(e))
        assert props[0].type.kind == "bool"


def test_every_check_types_its_own_trees():
    from commonupproad.uppaal.lang.parser import parse_declarations
    text = "const int K = 3; int w[K]; int step(int a) { return a * K + 1; }"
    first, _ = parse_declarations(text)
    again, _ = parse_declarations(text)
    assert first == again and not any(a is b for a, b in zip(first, again))  # fresh trees every time
    one = check_model(nta(text, template("P"), "system P;")).model
    other = check_model(nta(text, template("P"), "system P;")).model
    assert not any(a is b for a, b in zip(one.declarations, other.declarations))


def test_a_verifiers_query_typing_types_the_networks_own_declaration_trees(tmp_path):
    from commonupproad.uppaal.verify import Verifier, read_queries
    m = tmp_path / "m.xml"
    m.write_text(nta("int[0,4] n = 1; double d = 0.5; int bump(int a) { return a + 1; }",
                     template("P", trans=edge(guard="n < 4", assignment="n = bump(n)")), "system P;"))
    v = Verifier(m)
    compiled = v.net.checked.declarations  # the trees the network's evaluator compiled: the checker's
    assert compiled and all(isinstance(e.type, Type) for e in iter_exprs(list(compiled)))
    q = read_queries(None, ["E<> n * d >= 1.5", "A[] n <= 4"])
    r = v.run(q)
    assert [x.verdict for x in r] == ["satisfied", "satisfied"]
    assert v.checked is v.net.checked  # the queries are typed in the same checked scopes
    prop = q[0].query.formula.body
    assert prop.args[0].type.kind == "double" and prop.args[0].args[0].type.lo == 0  # n * d: int[0,4] * double


# ------------------------------------------------- the checker's types against the evaluator's own
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

_DECLS = ("int i = 3; int[0,5] r = 2; bool b = true; double d = 1.5; int a[3] = {1, 2, 3};\n"
          "typedef struct { int k; double w; } S; S s = {1, 0.25};\n"
          "double half(int x) { return x / 2.0; } int twice(int x) { return 2 * x; }")
_LEAVES = ["i", "r", "b", "d", "a[1]", "a[r % 3]", "s.k", "s.w", "half(i)", "twice(r)", "0", "3", "0.5", "true"]


def _texts():
    def extend(children):
        return st.one_of(
            st.tuples(st.sampled_from(["-", "!"]), children).map(lambda p: f"{p[0]}({p[1]})"),
            st.tuples(children, st.sampled_from(["+", "-", "*", "<", "<=", "==", "!=", "&&", "||"]), children).map(
                lambda p: f"({p[0]} {p[1]} {p[2]})"),
            st.tuples(children, st.sampled_from(["/ 2", "/ 2.0"])).map(lambda p: f"({p[0]} {p[1]})"),
            st.tuples(children, children, children).map(lambda p: f"({p[0]} ? {p[1]} : {p[2]})"),
        )
    return st.recursive(st.sampled_from(_LEAVES), extend, max_leaves=5)


@pytest.fixture(scope="module")
def typing_pair():
    from commonupproad.uppaal.evaluate import Evaluator
    model = check_model(nta(_DECLS, template("P"), "system P;")).model
    return model, Evaluator(_DECLS)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=_texts())
def test_the_checkers_types_are_the_evaluators(typing_pair, text):
    """Every node's kind (int, bool or double) as the checker writes it is the kind of the value the
    evaluator's compiled code has for the same node."""
    from commonupproad.uppaal.evaluate.compiler import FunctionCompiler
    from commonupproad.uppaal.evaluate.runtime import EvaluationError
    from commonupproad.uppaal.lang import check_property
    from commonupproad.uppaal.lang.parser import parse_expression
    model, ev = typing_pair
    e = parse_expression(text)
    diags = check_property(model, e)
    fc = FunctionCompiler(ev._module, None, const_only=False)
    if diags:  # the checker refuses (a double as a condition, ...); the evaluator is no type checker
        return
    for node in iter_exprs(e):
        try:
            got = fc.expr(node, ev._scope).t.kind
        except EvaluationError as err:
            raise AssertionError(f"{text}: the evaluator refuses what the checker typed: {err}") from None
        assert got == node.type.kind, (text, node.kind, node.op, node.type.kind, got)


# ------------------------------------------------- the compiler reads the checker's types, never its own
def test_the_compiler_refuses_a_tree_the_checker_did_not_type():
    from commonupproad.uppaal.evaluate.compiler import FunctionCompiler, ModuleCompiler, builtin_scope
    from commonupproad.uppaal.evaluate.expressions import Scope
    from commonupproad.uppaal.evaluate.runtime import EvaluationError
    from commonupproad.uppaal.lang.parser import parse_declarations, parse_expression
    module = ModuleCompiler()
    decls, _ = parse_declarations("int[0,5] n = 2; double f(int k) { return k * 0.5; }")  # parsed, unchecked
    with pytest.raises(EvaluationError, match="^1:10: internal error: the declaration of 'n' was not typed"):
        module.declare(decls, Scope(builtin_scope()))
    with pytest.raises(EvaluationError, match=r"internal error: a 'binary' expression the checker did not type"):
        FunctionCompiler(module, None).expr(parse_expression("1 + 2.5"), Scope(builtin_scope()))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_mixed_int_double_arithmetic_compiles_with_the_checkers_types(seed):
    """int / int truncates, int * double is double: the evaluator's values follow the types the checker wrote
    on the nodes (random operands, the expected values computed here in plain Python)."""
    import random
    from commonupproad.uppaal.evaluate import Evaluator
    from commonupproad.uppaal.lang.parser import parse_expression
    rng = random.Random(seed)
    n, k, d = rng.randint(-50, 50), rng.randint(1, 9), rng.choice([0.25, 1.5, -2.75])
    ev = Evaluator.from_declarations(f"int n = {n}; int k = {k}; double d = {d};\n"
                                     "double mixed() { return n / k + n * d; }\n"
                                     "int whole() { return n / k * k + n % k; }")
    trunc = int(n / k)  # C division truncates toward zero
    assert ev.call("mixed") == pytest.approx(trunc + n * d)
    assert ev.call("whole") == n and isinstance(ev.call("whole"), int)
    tree = parse_expression("n / k + n * d")
    ev._typed(tree, "")
    assert (tree.type.kind, tree.args[0].type.kind, tree.args[1].type.kind) == ("double", "int", "double")
    assert ev.eval("n / k + n * d") == pytest.approx(trunc + n * d)


def test_each_instance_is_typed_with_its_arguments(tmp_path):
    """A template whose array size and integer range come from its constant parameter: every instance
    compiles with its own shapes and ranges (storing N into int[0,N] is fine, N + 1 is out of range)."""
    from commonupproad.uppaal.verify import Verifier, VerificationAborted, build_network, read_queries
    tm = template("P", params="const int N", decl="int a[N]; int[0,N] k;",
                  trans=edge(guard="k < N", assignment="k = k + 1, a[k - 1] = k"))
    net = build_network(nta("", tm, "P1 = P(2); P2 = P(3);\nsystem P1, P2;"))
    assert (net.var_types["T0_a"].size, net.var_types["T1_a"].size) == (2, 3)
    assert (net.var_types["T0_k"].hi, net.var_types["T1_k"].hi) == (2, 3)
    sizes = [next(d.declared.size for d in p.typed.declarations if d.name == "a") for p in net.processes]
    assert sizes == [2, 3]  # each process keeps the trees typed for it
    m = tmp_path / "m.xml"
    m.write_text(nta("", tm, "P1 = P(2); P2 = P(3);\nsystem P1, P2;"))
    rs = Verifier(m).run(read_queries(None, ["E<> P2.k == 3 && P2.a[2] == 3", "A[] P1.k <= 2"]))
    assert [r.verdict for r in rs] == ["satisfied", "satisfied"]
    shadow = nta("const int N = 9;", tm, "P1 = P(2);\nsystem P1;")  # the parameter N hides the global N
    assert build_network(shadow).var_types["T0_a"].size == 2
    over = template("P", params="const int N", decl="int[0,N] k;", trans=edge(assignment="k = N + 1"))
    m.write_text(nta("", over, "P1 = P(2);\nsystem P1;"))
    with pytest.raises(VerificationAborted, match=r"value 3 out of range \[0,2\]"):
        Verifier(m).run(read_queries(None, ["E<> P1.k == 0 && false"]))


def test_the_compilers_arithmetic_is_the_type_on_the_node():
    """The compiler computes with ints or doubles as the node's type says, not from its operands: the same
    tree ``n / k`` over two ints truncates when typed int and divides exactly when (for this test) typed
    double."""
    from commonupproad.uppaal.evaluate import Evaluator
    from commonupproad.uppaal.evaluate.compiler import FunctionCompiler
    from commonupproad.uppaal.lang.parser import parse_expression
    from commonupproad.uppaal.lang.types import DOUBLE
    ev = Evaluator.from_declarations("int n = 7; int k = 2;")
    tree = parse_expression("n / k")
    ev._typed(tree, "")

    def value():
        fc = FunctionCompiler(ev._module, None, const_only=False)
        r = fc.expr(tree, ev._scope)
        return r.t.kind, ev._module.run_expr(fc, fc.need(r, "'1:1'"), "n / k")

    assert value() == ("int", 3)
    tree.type = DOUBLE
    assert value() == ("double", 3.5)
