"""The network's successor function against its reference enumeration.

``Network.successors`` sorts the edges of each location vector once (guard-free moves, their targets,
controllability and invariants precomputed); ``Network.successors_reference`` enumerates every edge of
every process afresh for each state.  Both must give the same successors, in the same order, with the
same labels and cost changes, and fail with the same message: on the paper's models (and perturbed
copies nobody tuned), on our own exports, and on random small networks with every synchronisation
construct the verifier treats."""
from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from commonupproad.uppaal.verify import Limits, VerificationAborted, Verifier, build_network, explore, read_queries

from model_text import perturbed_paper_model
from test_verify import nta, template

PAPER = Path(__file__).resolve().parents[2].parent / "shared" / "uppaal" / "paper-exp1"
PAPER_MODELS = sorted(PAPER.glob("*_generated_lanelet.xml")) if PAPER.is_dir() else []
NO_PAPER = pytest.mark.skipif(not PAPER_MODELS, reason=f"the paper's models not found under {PAPER}")


def _reference_graph(source, max_states=None):
    net = build_network(source, native=False)
    net.successors = net.successors_reference
    return explore(net, Limits(max_states=max_states))


def assert_same_successors(net, states) -> int:
    """Every state's successors equal the reference's; returns the number of successors compared."""
    n = 0
    for s in states:
        fast, ref = net.successors(s), net.successors_reference(s)
        assert fast == ref, net.describe_state(s)
        n += len(ref)
    return n


def assert_same_graph(source, max_states=None) -> None:
    g = explore(build_network(source, native=False), Limits(max_states=max_states))
    r = _reference_graph(source, max_states)
    assert g.states == r.states
    assert g.succ == r.succ
    assert g.delay == r.delay
    assert g.complete == r.complete


@NO_PAPER
@pytest.mark.parametrize("perturbed", [False, True])
def test_tutorial_model_successors_equal_reference(tmp_path, perturbed):
    path = next(p for p in PAPER_MODELS if p.name.startswith("ZAM_Tutorial"))
    if perturbed:
        text = perturbed_paper_model(path.read_text(), seed=7)
        assert text != path.read_text()
        path = tmp_path / "perturbed.xml"
        path.write_text(text)
    net = build_network(path)
    g = explore(net, Limits(max_states=600))
    assert len(g) == 600
    assert assert_same_successors(net, g.states) > 600


@NO_PAPER
@pytest.mark.parametrize("perturbed", [False, True])
def test_tutorial_model_learned_effects_equal_reference(tmp_path, perturbed):
    """Moves whose effects were learned (resets, decisions on counters, the delay) give the
    reference's successors on every state of a 3,000-state prefix, and the learned effects are used."""
    path = next(p for p in PAPER_MODELS if p.name.startswith("ZAM_Tutorial"))
    if perturbed:
        path = tmp_path / "perturbed.xml"
        path.write_text(perturbed_paper_model(next(p for p in PAPER_MODELS
                                                   if p.name.startswith("ZAM_Tutorial")).read_text(), seed=3))
    net = build_network(path)
    g = explore(net, Limits(max_states=3000))
    learned = [m for plan in net._plans.values() if plan for m in plan.learned.values() if m is not None]
    assert sum(m.reused for m in learned) > 1000
    assert any(m.visible for m in learned if m.reused) and any(not m.visible for m in learned if m.reused)
    assert any(not m.on for m in learned)  # the obstacles' and the ego's updates: rarely reused, not learned
    assert assert_same_successors(net, g.states) > 3000
    assert g.states == _reference_graph(path, 3000).states


@NO_PAPER
@pytest.mark.slow
@pytest.mark.parametrize("path", PAPER_MODELS, ids=[p.name.split("_generated")[0] for p in PAPER_MODELS])
def test_paper_model_successors_equal_reference(path):
    net = build_network(path)
    g = explore(net, Limits(max_states=3000))
    assert_same_successors(net, g.states)
    assert_same_graph(path, max_states=1500)


@pytest.mark.slow
def test_exported_model_successors_equal_reference(tmp_path):
    """Our own export of a demo game: the same graph both ways, and the verifier's verdicts with it."""
    from commonupproad.game import GameModel
    from commonupproad.scenario.demos import DEMOS
    from commonupproad.scenario.loader import load_task
    from commonupproad.uppaal.export import export_uppaal

    game = GameModel.from_task(load_task(DEMOS["overtake"].write(tmp_path)), "unicycle", horizon=2)
    export_uppaal(game, tmp_path / "m.xml")
    assert_same_graph(tmp_path / "m.xml")


def test_minimum_cost_successors_carry_the_same_cost_changes():
    """With a cost clock (minE): rates per location, an edge adding to it; every successor's cost
    change is the reference's."""
    t = template("P", [("a", "A", "c' == 2"), ("b", "B", "c' == 5 &amp;&amp; x &lt;= 1")],
                 [("a", "b", {"assignment": "x = 0"}, True),
                  ("b", "a", {"guard": "x &gt;= 1", "assignment": "c = c + 1"}, False)], "a", decl="clock x;")
    xml = nta("hybrid clock c; clock t;", t, "system P;")
    v = Verifier(xml)
    r = v.run(read_queries(None, ["strategy lo = minE(c) [<=3] : <> t >= 3"]))[0]
    assert r.verdict == "satisfied" and r.value == pytest.approx(6.0)
    net = v.net
    assert net.cost is not None
    assert assert_same_successors(net, v.graph.states) > 0
    assert any(cst is not None and cst[0] == "+" for s in v.graph.states for _, _, _, cst in net.successors(s))
    # the verifier explored without the cost clock and worked its changes out for minE: the same as an
    # exploration that follows the clock
    g = explore(net)
    assert g.costs is not None and g.states == v.graph.states and g.costs == v.graph.costs


@NO_PAPER
def test_tutorial_minimum_cost_with_costs_worked_out_after_the_game_equals_a_costed_exploration():
    """ZAM_Tutorial's three queries at a clock ceiling of 10 (query 3 compares time with MAXTIME): the
    cost changes minE works out on the graph explored for E[] and control: A[] equal those of an
    exploration that follows the cost clock, and so does minE's value."""
    path = next(p for p in PAPER_MODELS if p.name.startswith("ZAM_Tutorial"))
    v = Verifier(path)
    rs = v.run(read_queries(PAPER / "query_exp1.q"))
    assert [r.verdict for r in rs] == ["satisfied"] * 3
    g = explore(v.net)
    assert g.states == v.graph.states and g.costs == v.graph.costs


def test_evaluation_errors_are_the_references():
    """An update that leaves its range aborts with the reference's message, naming the edge."""
    t = template("P", [("a", "A")], [("a", "a", {"guard": "n &lt; 9", "assignment": "n = n + 2"})], "a")
    xml = nta("int[0,4] n = 0;", t, "system P;")
    net = build_network(xml)
    state = net.initial
    for _ in range(2):
        (state, _, _, _), _ = net.successors(state)
    with pytest.raises(VerificationAborted) as fast:
        net.successors(state)
    with pytest.raises(VerificationAborted) as ref:
        net.successors_reference(state)
    assert str(fast.value) == str(ref.value)
    assert "edge" in str(fast.value)


# ------------------------------------------------------------------ random networks
KINDS = ["", "", "", "urgent", "committed"]
CHANNELS = "chan c; broadcast chan b; urgent chan u; urgent broadcast chan ub; chan arr[2];"
SYNCS = ["", "", "c!", "c?", "b!", "b?", "u!", "u?", "ub!", "ub?", "arr[0]!", "arr[k % 2]?", "arr[1]!"]


@st.composite
def networks(draw):
    nproc = draw(st.integers(1, 3))
    templates, names = [], []
    for p in range(nproc):
        nloc = draw(st.integers(1, 3))
        locs = []
        for i in range(nloc):
            kind = draw(st.sampled_from(KINDS))
            inv = draw(st.sampled_from(["", "", f"x{p} &lt;= 2", f"x{p} &lt;= 3"]))
            locs.append((f"l{i}", f"L{i}", inv, kind))
        edges = []
        for _ in range(draw(st.integers(0, 4))):
            src, dst = draw(st.integers(0, nloc - 1)), draw(st.integers(0, nloc - 1))
            labels = {}
            sync = draw(st.sampled_from(SYNCS))
            sel = draw(st.booleans())
            if sel or "k" in sync:
                labels["select"] = "k : int[0,2]"
            guard = draw(st.sampled_from(["", "", "n &lt; 3", "n != 1", f"x{p} &gt;= 1", "m[0] == 0"]))
            if sel and draw(st.booleans()):
                guard = (guard + " &amp;&amp; " if guard else "") + "k != n"
            if guard:
                labels["guard"] = guard
            if sync:
                labels["synchronisation"] = sync
            upd = draw(st.sampled_from(["", "n = (n + 1) % 4", f"x{p} = 0", "m[n % 2] = 1 - m[n % 2]",
                                        "n = (n + k) % 4" if "select" in labels else "n = 0",
                                        "m[0] = m[1]", "m[1] = 1, m[0] = m[1]", f"n = 3, x{p} = 1"]))
            if upd:
                labels["assignment"] = upd
            edges.append((f"l{src}", f"l{dst}", labels, draw(st.booleans())))
        templates.append(template(f"P{p}", locs, edges, "l0", decl=f"clock x{p};"))
        names.append(f"P{p}")
    return nta(f"int[0,3] n = 0; int[0,1] m[2]; {CHANNELS}", "".join(templates),
               f"system {', '.join(names)};")


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(networks(), st.sampled_from([1, 3, 10 ** 9]), st.sampled_from([0, 2, 10 ** 9]))
def test_random_networks_successors_equal_reference(xml, compile_after, warmup):
    """``compile_after``: the states after which a location vector's partial loads and reads are
    compiled (both kinds are run); ``warmup``: the uses of a move's code before its effects are
    learned (0: from the first use; 10 ** 9: never)."""
    from commonupproad.uppaal.verify.effects import MoveEffects
    from commonupproad.uppaal.verify.network import _Plan

    saved = _Plan.COMPILE_AFTER, MoveEffects.WARMUP
    _Plan.COMPILE_AFTER, MoveEffects.WARMUP = compile_after, warmup
    try:
        _random_network_check(xml)
    finally:
        _Plan.COMPILE_AFTER, MoveEffects.WARMUP = saved


def _random_network_check(xml):
    net = build_network(xml, native=False)
    ref = build_network(xml, native=False)
    ref.successors = ref.successors_reference
    try:
        g = explore(net, Limits(max_states=400))
    except VerificationAborted as e:
        with pytest.raises(VerificationAborted) as r:
            explore(ref, Limits(max_states=400))
        assert str(r.value) == str(e)
        return
    r = explore(ref, Limits(max_states=400))
    assert g.states == r.states
    assert g.succ == r.succ
    assert g.delay == r.delay
    assert_same_successors(net, g.states)


def test_touched_variables_cover_callees_references_and_shadowed_names():
    """What an update may touch: globals named by its callees and passed as references, and a global
    whose name a local shadows elsewhere in the same function (a superset is safe; a missing variable
    would leave a stale value in the namespace)."""
    decl = ("int a = 0; int b = 0; int c = 0; int d = 0;"
            "void bump(int &amp;r) { r = (r + 1) % 3; }"
            "void f() { bump(b); a = c; { int d = 5; d = d + 1; } }")
    t = template("P", [("x", "X"), ("y", "Y")], [("x", "y", {"assignment": "f()"}), ("y", "x", {})], "x")
    net = build_network(nta(decl, t, "system P;"))
    upd = net.processes[0].edges[0][0].update
    assert net.touched(upd) == frozenset({"g_a", "g_b", "g_c", "g_d"})
    g = explore(net)
    assert len(g) == 6  # b cycles through 0, 1, 2 in X and Y
    assert assert_same_successors(net, g.states) > 0
