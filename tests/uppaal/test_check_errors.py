"""Mutated models each produce the expected diagnostic at the expected place."""

from __future__ import annotations

import os

import pytest

from model_text import SHARED, edge, nta, template

from commonupproad.uppaal.lang import UppaalModelError, check_model


TUTORIAL = os.path.join(SHARED, "paper-exp1", "ZAM_Tutorial-1_2_T-1_generated_lanelet.xml")
TRAFFIC = os.path.join(SHARED, "stratego", "traffic_light_model.xml")
needs_shared = pytest.mark.skipif(not (os.path.exists(TUTORIAL) and os.path.exists(TRAFFIC)),
                                  reason="shared UPPAAL models not available")


def mutate(tmp_path, src, old, new, count=1):
    with open(src, encoding="utf-8") as f:
        text = f.read()
    assert text.count(old) >= 1, old
    text = text.replace(old, new, count)
    out = tmp_path / "mutant.xml"
    out.write_text(text, encoding="utf-8")
    return out


def first_error(res):
    assert not res.ok
    return res.errors[0]


def assert_error(res, where, fragment):
    hits = [d for d in res.errors if d.where == where and fragment in d.message]
    assert hits, [str(d) for d in res.errors]
    return hits[0]


# -- mutations of real shared models ---------------------------------------------------

@needs_shared
def test_undeclared_variable_in_guard(tmp_path):
    p = mutate(tmp_path, TUTORIAL, "counter==MAXTIME", "counter==MAXTIMEX")
    d = first_error(check_model(p))
    assert d.where.startswith("template Decisions, transition ") and d.where.endswith(", guard")
    assert "undeclared identifier 'MAXTIMEX'" in d.message
    assert (d.line, d.column) == (1, 10)


@needs_shared
def test_wrong_arity_call(tmp_path):
    p = mutate(tmp_path, TUTORIAL, "updateDis(dStateEgo,shapeEgo)", "updateDis(dStateEgo)")
    d = first_error(check_model(p))
    assert d.where.endswith(", assignment") and d.where.startswith("template ")
    assert "function 'updateDis' expects 2 arguments but got 1" in d.message


@needs_shared
def test_builtin_wrong_arity(tmp_path):
    p = mutate(tmp_path, TUTORIAL, "sqrt(pow(rx1 - rx2, 2)", "sqrt(pow(rx1 - rx2)")
    d = first_error(check_model(p))
    assert d.where == "global declaration"
    assert "function 'pow' expects 2 arguments but got 1" in d.message


@needs_shared
def test_assignment_to_const(tmp_path):
    p = mutate(tmp_path, TUTORIAL, "timer=0,counter=0", "timer=0,MAXTIME=0")
    d = first_error(check_model(p))
    assert d.where.endswith(", assignment") and "template Decisions" in d.where
    assert d.message == "assignment to constant 'MAXTIME'"


@needs_shared
def test_unknown_struct_field(tmp_path):
    p = mutate(tmp_path, TUTORIAL, "dStateEgo.detection.reach", "dStateEgo.detection.reached")
    d = first_error(check_model(p))
    assert "has no field 'reached'" in d.message


@needs_shared
def test_sync_on_non_channel(tmp_path):
    p = mutate(tmp_path, TUTORIAL, "begin!", "counter!")
    d = first_error(check_model(p))
    assert d.where.startswith("template Decisions, transition ") and d.where.endswith("synchronisation")
    assert "not a channel" in d.message and "'counter'" in d.message


@needs_shared
def test_missing_init(tmp_path):
    p = mutate(tmp_path, TRAFFIC, '<init ref="', '<initx ref="')
    d = first_error(check_model(p))
    assert d.where == "template East" and "no initial location" in d.message


@needs_shared
def test_transition_to_unknown_location(tmp_path):
    import re
    text = open(TRAFFIC, encoding="utf-8").read()
    m = re.search(r'<target ref="(id\d+)"/>', text)
    p = mutate(tmp_path, TRAFFIC, m.group(0), '<target ref="nowhere"/>')
    d = first_error(check_model(p))
    assert "transition target 'nowhere' is not a location" in d.message
    assert d.where.startswith("template ") and ", transition " in d.where


@needs_shared
def test_syntax_error_in_declaration_with_position(tmp_path):
    p = mutate(tmp_path, TRAFFIC, "int E, S;", "int E S;")
    d = first_error(check_model(p))
    assert d.where == "global declaration"
    assert d.message.startswith("syntax error:")
    assert (d.line, d.column) == (2, 7)
    with pytest.raises(UppaalModelError) as ei:
        check_model(p).raise_if_errors()
    msg = str(ei.value)
    assert "\n" not in msg and "global declaration:2:7" in msg


@needs_shared
def test_unknown_template_in_system(tmp_path):
    p = mutate(tmp_path, TRAFFIC, "system  East,", "system  Eastt,")
    d = first_error(check_model(p))
    assert d.where == "system declaration"
    assert "unknown process or template 'Eastt'" in d.message


@needs_shared
def test_unknown_template_in_instantiation(tmp_path):
    p = mutate(tmp_path, TUTORIAL, "= MovingObs(", "= MovingObz(")
    d = first_error(check_model(p))
    assert d.where == "system declaration" and "unknown template 'MovingObz'" in d.message


@needs_shared
def test_derivative_outside_invariant(tmp_path):
    p = mutate(tmp_path, TRAFFIC, "y=0,\ncl=3", "y=0,\ncl=Q'")
    d = first_error(check_model(p))
    assert "only allowed in invariants" in d.message


# -- small inline models ----------------------------------------------------------------

def check(glob_decl="", templates=None, system="system P;"):
    return check_model(nta(glob_decl, template() if templates is None else templates, system))


def test_well_formed_minimal_model():
    assert check("int x;").ok


def test_select_type_must_be_bounded():
    r = check("int x;", template(trans=edge(select="i : int", guard="i == x")))
    assert_error(r, "template P, transition e1, select", "must have a bounded integer")


def test_guard_must_be_boolean():
    r = check("double d;", template(trans=edge(guard="d + 1.0")))
    assert_error(r, "template P, transition e1, guard", "guard must be boolean")


def test_double_assigned_to_int():
    r = check("int x; double d;", template(trans=edge(assignment="x = d")))
    assert_error(r, "template P, transition e1, assignment", "cannot assign double")


def test_index_on_non_array_and_member_on_non_struct():
    r = check("int x; int y;", template(trans=edge(assignment="x = y[0], x = y.f")))
    assert_error(r, "template P, transition e1, assignment", "is not an array")
    assert_error(r, "template P, transition e1, assignment", "non-struct type")


def test_index_out_of_bounds():
    r = check("int a[3];", template(trans=edge(assignment="a[3] = 1")))
    assert_error(r, "template P, transition e1, assignment", "out of bounds")


def test_template_parameter_in_scope_and_out_of_scope():
    tp = template("P", params="const int k", trans=edge(guard="k == 1"))
    tq = template("Q", trans=edge(guard="k == 1"))
    r = check("", tp + tq, "P1 = P(1);\nsystem P1, Q;")
    assert [d.where for d in r.errors] == ["template Q, transition e1, guard"]


def test_template_local_not_visible_elsewhere():
    tp = template("P", decl="int mine;")
    tq = template("Q", trans=edge(assignment="mine = 1"))
    r = check("", tp + tq, "system P, Q;")
    assert_error(r, "template Q, transition e1, assignment", "undeclared identifier 'mine'")


def test_derivative_of_non_clock():
    locs = '<location id="id0"><label kind="invariant">x\' == 1</label></location>'
    r = check("int x;", template(locs=locs))
    assert_error(r, "template P, location id0, invariant", "non-clock")


def test_reference_argument_must_be_variable():
    r = check("void f(int &r) { r = 1; } void g() { f(3); }")
    assert_error(r, "global declaration", "must be a variable")


def test_const_passed_to_non_const_reference():
    r = check("const int K = 1; void f(int &r) { r = 1; } void g() { f(K); }")
    assert_error(r, "global declaration", "non-const reference")


def test_return_type_errors():
    r = check("void f() { return 1; } int g() { return; }")
    msgs = [d.message for d in r.errors]
    assert any("void function" in m for m in msgs) and any("without a value" in m for m in msgs)


def test_wrong_argument_type():
    r = check("typedef struct { int a; } S; S s; void f(int v) { } void g() { f(s); }")
    assert_error(r, "global declaration", "argument 1 of function 'f'")


def test_redeclaration_and_unknown_type():
    r = check("int x; bool x; Foo y;")
    assert_error(r, "global declaration", "redeclaration of 'x'")
    assert_error(r, "global declaration", "unknown type 'Foo'")


def test_too_many_initialisers():
    r = check("int a[2] = {1, 2, 3};")
    assert_error(r, "global declaration", "too many initialisers")


def test_const_without_initialiser():
    assert_error(check("const int K;"), "global declaration", "has no initialiser")


def test_template_arity_in_instantiation():
    tp = template("P", params="const int k, int &r")
    r = check("int v;", tp, "P1 = P(1);\nsystem P1;")
    assert_error(r, "system declaration", "template 'P' expects 2 arguments but got 1")


def test_template_with_reference_params_needs_instantiation():
    r = check("", template("P", params="int &r"), "system P;")
    assert_error(r, "system declaration", "must be instantiated")


def test_duplicate_in_system_line_and_missing_system_line():
    assert_error(check("", None, "system P, P;"), "system declaration", "listed twice")
    assert_error(check("", None, "int z;"), "system declaration", "no 'system' line")


def test_duplicate_location_ids_and_unknown_init():
    locs = '<location id="id0"/><location id="id0"/>'
    r = check("", template(locs=locs))
    assert_error(r, "template P", "duplicate location id 'id0'")
    r = check("", template(init="id9"))
    assert_error(r, "template P", "initial location 'id9'")


def test_syntax_error_in_label_and_parameter():
    r = check("int x;", template(trans=edge(guard="x == ")))
    d = assert_error(r, "template P, transition e1, guard", "syntax error")
    assert (d.line, d.column) == (1, 6)
    r = check("", template("P", params="int &"), "system P;")
    assert_error(r, "template P, parameter", "syntax error")


def test_sync_requires_direction():
    r = check("chan c;", template(trans=edge(synchronisation="c")))
    assert_error(r, "template P, transition e1, synchronisation", "expected '!' or '?'")


def test_channel_array_sync_and_bad_index():
    r = check("chan c[2]; double d;", template(trans=edge(synchronisation="c[d]!")))
    assert_error(r, "template P, transition e1, synchronisation", "array index must be an integer")


def test_malformed_xml():
    r = check_model("<nta><declaration></nta>")
    assert r.errors[0].where == "XML document" and "malformed XML" in r.errors[0].message


def test_call_of_undeclared_function_in_location_invariant():
    locs = '<location id="id0"><name>A</name><label kind="invariant">nope(1)</label></location>'
    r = check("", template(locs=locs))
    assert_error(r, "template P, location id0 (A), invariant", "undeclared function 'nope'")


def test_hybrid_on_non_clock():
    assert_error(check("hybrid int q;"), "global declaration", "'hybrid' applies only to clocks")


# -- absolute positions in the XML file (file:line:col) ---------------------------------

def _at(path_or_text, d) -> str:
    text = path_or_text if isinstance(path_or_text, str) and path_or_text.lstrip().startswith("<") else \
        open(path_or_text, encoding="utf-8").read()
    assert d.file_line > 0 and d.file_column > 0, str(d)
    return text.splitlines()[d.file_line - 1][d.file_column - 1:]


@needs_shared
@pytest.mark.parametrize("old,new,name", [
    ("counter==MAXTIME", "counter==MAXTIMEX", "MAXTIMEX"),            # a guard label
    ("const uint8_t MAXTIME = 10;", "const uint8_t MAXTIME = 10; int kk = UNDEFINED_K;", "UNDEFINED_K"),  # global
    ("counter!=MAXTIME", "counter!=MAXTIME &amp;&amp; zz_undef", "zz_undef"),  # after a line break, entities
])
def test_file_positions_point_at_the_error(tmp_path, old, new, name):
    p = mutate(tmp_path, TUTORIAL, old, new)
    res = check_model(p)
    d = next(d for d in res.errors if name in d.message)
    assert _at(p, d).startswith(name)
    assert d.located(str(p)).startswith(f"{p}:{d.file_line}:{d.file_column}: error: ")


def test_file_positions_count_entities_as_one_character():
    # '&lt;' (4 raw characters) precedes the error on the same line
    text = nta("int a;\nbool b = a &lt; 3 &amp;&amp; zz;", system="system P;",
               templates=template()).replace("&amp;lt;", "&lt;").replace("&amp;amp;", "&amp;")
    res = check_model(text)
    d = next(d for d in res.errors if "'zz'" in d.message)
    assert (d.line, d.column) == (2, 19) and _at(text, d).startswith("zz;")


def test_file_positions_in_template_declaration_label_and_cdata():
    decl = "int q;\nvoid f() { q = undeclared_fn(); }"
    tpl = template(decl=decl, trans=edge(guard="q > nope"))
    text = nta("int g;", tpl)
    res = check_model(text)
    d1 = next(d for d in res.errors if "undeclared_fn" in d.message)
    d2 = next(d for d in res.errors if "'nope'" in d.message)
    assert _at(text, d1).startswith("undeclared_fn") and _at(text, d2).startswith("nope")
    cdata = text.replace("<declaration>int g;</declaration>", "<declaration><![CDATA[int g;\nint h = www;]]>"
                         "</declaration>")
    d3 = next(d for d in check_model(cdata).errors if "'www'" in d.message)
    assert _at(cdata, d3).startswith("www")


def test_structural_errors_point_at_the_element_line():
    text = nta("", template(locs='<location id="id0"/>\n<location id="id0"/>'))
    d = next(d for d in check_model(text).errors if "duplicate location id" in d.message)
    assert d.file_line >= 1 and d.file_column == 0
    assert d.located("m.xml").startswith(f"m.xml:{d.file_line}:1: error:")


def test_xml_syntax_error_has_its_file_position():
    d = check_model("<nta>\n<declaration>int a;</declaratio>\n</nta>").errors[0]
    assert d.file_line == 2 and d.file_column > 0
