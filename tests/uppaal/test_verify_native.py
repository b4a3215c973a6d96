"""Native (numba) kernels of the model's stateless functions against their generated Python.

The generated Python is the reference: a kernel must give the same result, leave the same values in
its reference parameters and fail where the reference fails; a network whose kernels run from the
first call must explore the same graph as one without kernels.
"""
from __future__ import annotations

import copy
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from commonupproad.uppaal.evaluate.runtime import EvaluationError
from commonupproad.uppaal.verify import Limits, build_network, explore
from commonupproad.uppaal.verify.verifier import Verifier, read_queries

from model_text import perturbed_paper_model
from test_verify import nta, run_cli, template

PAPER = Path(__file__).resolve().parents[2].parent / "shared" / "uppaal" / "paper-exp1"
PAPER_MODELS = sorted(PAPER.glob("*_generated_lanelet.xml")) if PAPER.is_dir() else []

# a road-test-like function: loops over a constant table, integer geometry, a reference parameter
DECL = """
const int N = 4;
typedef struct { int x; int y; } P;
const P BOX[N] = {{0, 0}, {40, 0}, {40, 30}, {0, 30}};
int[-100, 100] px = 0;
int[-100, 100] py = 0;
int cross(P a, P b, P c) { return (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x); }
bool inside(P p, int &amp;sides) {
  int i; int s = 0;
  for (i = 0; i &lt; N; i++) { if (cross(BOX[i], BOX[(i + 1) % N], p) &gt;= 0) s++; }
  sides = s;
  return s == N;
}
int score(int a[3], int k) {
  int i; int s = 0;
  for (i = 0; i &lt; 3; i++) s += a[i] * k / (i + 1);
  return s % 7;
}
int near(int a, int b) {
  int c[2][2] = {{1, 2}, {3, -4}};
  int i = (a % 2 + 2) % 2;
  double d = fmin(a * 1.0, b * 0.25) + fmax(0.5, a * 0.1);
  return fint(round(d)) + c[i][1] - c[1][i];
}
bool step_ok(int dx, int dy) {
  P q = {px + dx, py + dy}; int sides = 0; int a[3] = {px, py, dx};
  return inside(q, sides) &amp;&amp; score(a, dy + 2) != 3 &amp;&amp; near(px, dy) != 4;
}
void step(int dx, int dy) { px += dx; py += dy; }
"""


def _model() -> str:
    t = template("P", [("a", "A")], [("a", "a", {"select": "dx : int[-7,7], dy : int[-7,7]",
                                                 "guard": "step_ok(dx, dy)", "assignment": "step(dx, dy)"})],
                 "a")
    return nta(DECL, t, "system P;")


def _values(t):
    """A hypothesis strategy of values of the evaluator's type ``t`` (nested lists)."""
    if t.kind == "array":
        return st.lists(_values(t.elem), min_size=t.size, max_size=t.size)
    if t.kind == "struct":
        return st.tuples(*[_values(ft) for _, ft in t.fields]).map(list)
    if t.kind == "bool":
        return st.booleans()
    lo, hi = max(t.lo, -2 ** 31), min(t.hi, 2 ** 31 - 1)
    return st.one_of(st.integers(-50, 50).filter(lambda v: lo <= v <= hi), st.integers(lo, hi))


def _args(params):
    """Strategy of argument lists in the generated calling convention (a scalar reference is a
    one-element container and its index)."""
    parts = []
    for _, pt, ref in params:
        if ref and pt.scalar:
            parts.append(_values(pt).map(lambda v: [[v], 0]))
        else:
            parts.append(_values(pt).map(lambda v: [v]))
    return st.tuples(*parts).map(lambda xs: [a for x in xs for a in x])


def _outcome(fn, args):
    try:
        return ("ok", fn(*args), args)
    except EvaluationError as e:
        return ("error", str(e), args)


def _check_wrapper(w, params, args):
    w.mode[0] = 1
    ref = _outcome(w.__wrapped__, copy.deepcopy(args))
    nat = _outcome(w, copy.deepcopy(args))
    assert nat == ref


def test_qualifying_functions_get_kernels():
    net = build_network(_model(), native_budget=0)
    assert net.native == ["f_inside", "f_near", "f_score"]  # step_ok reads the int px: no kernel, no memo
    assert net.kernels.compiled == ["f_cross", "f_inside", "f_near", "f_score"]
    assert set(net.kernels.refused) == {"f_step", "f_step_ok", "T0_f__lbl5", "T0_f__lbl6"}
    assert net.kernels.refused["f_step_ok"] == "state variable 'px'"


_NET: list = []


def _shared_net():
    if not _NET:
        _NET.append(build_network(_model(), native_budget=0))
    return _NET[0]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_kernel_equals_reference_on_random_arguments(data):
    net = _shared_net()
    funcs = {py: s for py, s in _syms(net).items() if py in net.kernels.compiled}
    for py, s in sorted(funcs.items()):
        w = _wrapper_for(net, py, s)
        _check_wrapper(w, s.params, data.draw(_args(s.params), label=py))


def _syms(net):
    out = {}
    for scope in [net.global_scope] + [p.scope for p in net.processes]:
        for s in scope.names.values():
            if getattr(s, "kind", None) == "func" and s.decl is not None:
                out[s.py] = s
    return out


_WRAPPERS: dict = {}


def _wrapper_for(net, py, sym):
    """The installed wrapper of an entry function, or one built for an inner kernel."""
    if py in net.kernels.wrappers:
        return net.kernels.wrappers[py]
    key = (id(net.kernels.kernels[py]), py)
    if key not in _WRAPPERS:
        from commonupproad.uppaal.evaluate import native

        built = native.compile_native(net.builder.module, {p: s for p, s in _syms(net).items()
                                                           if p in net.kernels.compiled}, [py], budget=0)
        _WRAPPERS[key] = built.wrappers[py]
    return _WRAPPERS[key]


def test_graph_with_kernels_equals_reference_graph():
    xml = _model()
    g_ref = explore(build_network(xml, native=False))
    net = build_network(xml, native_budget=0)
    g_nat = explore(net)
    assert g_nat.states == g_ref.states and g_nat.succ == g_ref.succ
    assert len(g_ref) > 50
    assert all(net.kernels.kernels[py].signatures for py in ("f_inside", "f_near", "f_score"))


def test_failed_check_falls_back_to_the_reference_error():
    """An out-of-range int in a kernel runs the reference, which reports UPPAAL's error."""
    net = build_network(_model(), native_budget=0)
    s = _syms(net)["f_score"]
    w = _wrapper_for(net, "f_score", s)
    args = [[2 ** 31 - 1, 2 ** 31 - 1, 5], 7]
    assert _outcome(w, copy.deepcopy(args)) == _outcome(w.__wrapped__, copy.deepcopy(args))
    assert _outcome(w, args)[0] == "error"


def _same_prefix(path, budget: int) -> None:
    g_ref = explore(build_network(path, native=False), Limits(max_states=budget))
    net = build_network(path, native_budget=0)
    g_nat = explore(net, Limits(max_states=budget))
    assert g_nat.states == g_ref.states and g_nat.succ == g_ref.succ
    if net.kernels is not None and net.kernels.wrappers:
        assert any(k.signatures for k in net.kernels.kernels.values())


@pytest.mark.slow  # compiles the paper's road and collision tests (tens of seconds on a cold cache)
@pytest.mark.skipif(not PAPER_MODELS, reason=f"paper models not found under {PAPER}")
def test_paper_ramp_graph_prefix_with_kernels_equals_reference():
    _same_prefix(next(p for p in PAPER_MODELS if p.name.startswith("ZAM_Ramp")), 400)


@pytest.mark.slow
@pytest.mark.parametrize("path", PAPER_MODELS or [pytest.param(None, marks=pytest.mark.skip(
    reason=f"paper models not found under {PAPER}"))], ids=[p.name.split("_generated")[0] for p in PAPER_MODELS]
    or ["none"])
def test_paper_graph_prefixes_with_kernels_equal_reference(path):
    _same_prefix(path, 1500)


@pytest.mark.slow
@pytest.mark.skipif(not PAPER_MODELS, reason=f"paper models not found under {PAPER}")
@pytest.mark.parametrize("seed", [1, 2])
def test_perturbed_paper_models_graph_prefixes_with_kernels_equal_reference(seed):
    """Copies of the Ramp and US101 models with moved obstacle trajectories (nobody tuned these)."""
    for prefix in ("ZAM_Ramp", "USA_US101"):
        path = next(p for p in PAPER_MODELS if p.name.startswith(prefix))
        text = perturbed_paper_model(path.read_text(encoding="utf-8"), seed)
        assert text != path.read_text(encoding="utf-8")
        _same_prefix(text, 1500)


@pytest.mark.slow
@pytest.mark.skipif(not PAPER_MODELS, reason=f"paper models not found under {PAPER}")
def test_paper_ramp_verdicts_and_states_with_and_without_kernels():
    path = next(p for p in PAPER_MODELS if p.name.startswith("ZAM_Ramp"))
    qs = read_queries(PAPER / "query_exp1.q")[:2]
    ref = Verifier(path, network=build_network(path, native=False)).run(qs)
    qs = read_queries(PAPER / "query_exp1.q")[:2]
    nat = Verifier(path, network=build_network(path, native_budget=0)).run(qs)
    assert [(r.verdict, r.states) for r in nat] == [(r.verdict, r.states) for r in ref]


def test_cached_machine_code_is_loaded_at_build_and_used_at_once():
    from commonupproad.uppaal.evaluate.native import cache_dir

    if cache_dir() is None:
        pytest.skip("no writable kernel cache directory")
    xml = _model()
    explore(build_network(xml, native_budget=0), Limits(max_states=30))  # compiles (or loads) every entry
    net = build_network(xml)
    assert net.kernels.cached == ["f_inside", "f_near", "f_score"]
    assert all(w.mode[0] == 1 for w in net.kernels.wrappers.values())
    assert net.kernels.path is not None and Path(net.kernels.path).is_file()


def test_without_a_cache_directory_kernels_wait_for_their_budget(monkeypatch):
    monkeypatch.setenv("COMMONUPPROAD_KERNEL_CACHE", "")
    net = build_network(_model())
    assert net.kernels.path is None and net.kernels.cached == []
    assert all(w.mode[0] == 0 for w in net.kernels.wrappers.values())


def test_a_damaged_kernel_module_in_the_cache_is_written_afresh(tmp_path, monkeypatch):
    monkeypatch.setenv("COMMONUPPROAD_KERNEL_CACHE", str(tmp_path))
    xml = _model()
    path = Path(build_network(xml).kernels.path)
    good = path.read_text(encoding="utf-8")
    path.write_text(good[: len(good) // 2] + "\n)(\n", encoding="utf-8")  # a cut-off write
    import sys

    sys.modules.pop(path.stem, None)
    net = build_network(xml)
    assert Path(net.kernels.path).read_text(encoding="utf-8") == good
    assert net.kernels.cached == []


def test_cli_kernels_now_and_off_give_the_same_answers(tmp_path):
    import json

    m = tmp_path / "walk.xml"
    m.write_text(_model(), encoding="utf-8")
    qs = ["E<> px == 30 && py == 20", "A[] px >= 0", "control: A[] py <= 25"]
    answers = {}
    for mode in ("now", "off", "auto"):
        r = run_cli(str(m), *[a for q in qs for a in ("-q", q)], "--json", "--kernels", mode)
        assert r.returncode == 0, r.stderr
        answers[mode] = [(d["verdict"], d["states"]) for d in map(json.loads, r.stdout.splitlines())]
    assert answers["now"] == answers["off"] == answers["auto"]
    r = run_cli(str(m), "-q", qs[0], "--kernels", "fast")
    assert r.returncode == 2 and "--kernels" in r.stderr


# ------------------------------------------------------------- kernels that name state variables
STATE_DECL = """
typedef struct { int[-50, 50] x; int[-50, 50] y; } P;
typedef struct { P p; bool hit; int[0,3] k; } S;
S s;
P q;
bool ok(int dx) { return s.p.x + dx &lt; 15 &amp;&amp; !s.hit; }
void move(int dx) { s.p.x = (s.p.x + dx) % 20; s.hit = s.p.x == q.x; q.y = (q.y + 1) % 3; s.k = (s.k + 1) % 4; }
void shift(P &amp;r) { r.x = (r.x + 1) % 5; s.p.y = r.x + s.p.y % 2; }
"""


def _state_model() -> str:
    t = template("P", [("a", "A")], [
        ("a", "a", {"select": "dx : int[0,3]", "guard": "ok(dx)", "assignment": "move(dx)"}),
        ("a", "a", {"assignment": "shift(s.p)"}),  # a part of a state variable the function names itself
        ("a", "a", {"guard": "s.k == 2", "assignment": "shift(q)"})], "a")
    return nta(STATE_DECL, t, "system P;")


def test_functions_naming_state_variables_get_kernels_with_the_same_graph():
    xml = _state_model()
    g_ref = explore(build_network(xml, native=False), Limits(max_states=3000))
    net = build_network(xml, native_budget=0)
    assert {"f_ok", "f_move", "f_shift"} <= set(net.kernels.wrappers)
    g_nat = explore(net, Limits(max_states=3000))
    assert g_nat.states == g_ref.states and g_nat.succ == g_ref.succ and len(g_ref) > 100
    assert all(net.kernels.kernels[py].signatures for py in ("f_ok", "f_move", "f_shift"))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(data=st.data())
def test_state_kernels_equal_reference_on_random_states_and_arguments(data):
    """Each kernel naming state variables, on random values of those variables and random arguments:
    the result, the references and the variables it leaves equal the generated Python's."""
    if not _STATE_NET:
        _STATE_NET.append(build_network(_state_model(), native_budget=0))
    net = _STATE_NET[0]
    syms = _syms(net)
    for py in ("f_ok", "f_move", "f_shift"):
        w, s = net.kernels.wrappers[py], syms[py]
        w.mode[0] = 1
        state = {g: data.draw(_ranged(net.var_types[g]), label=g) for g in ("g_s", "g_q")}
        args = data.draw(_args(s.params), label=py)
        alias = py == "f_shift" and data.draw(st.booleans(), label="alias")
        outs = []
        for fn in (w.__wrapped__, w):
            for g, v in state.items():
                net.ns[g] = copy.deepcopy(v)
            a = [net.ns["g_s"][0]] if alias else copy.deepcopy(args)  # shift(s.p): the reference runs
            outs.append((_outcome(fn, a)[:2], a, {g: copy.deepcopy(net.ns[g]) for g in state}))
        assert outs[1] == outs[0]


_STATE_NET: list = []


def _ranged(t):
    """Values of ``t`` with every int in its declared range."""
    if t.kind == "array":
        return st.lists(_ranged(t.elem), min_size=t.size, max_size=t.size)
    if t.kind == "struct":
        return st.tuples(*[_ranged(ft) for _, ft in t.fields]).map(list)
    if t.kind == "bool":
        return st.booleans()
    return st.integers(max(t.lo, -2 ** 31), min(t.hi, 2 ** 31 - 1))
