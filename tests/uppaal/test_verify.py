"""The UPPAAL network verifier on small networks authored here, checked against hand-derived answers and a
brute-force reading of the same automata."""
from __future__ import annotations

import itertools
import json
import subprocess
from pathlib import Path

import pytest

from commonupproad.uppaal.verify import (Limits, UnsupportedModel, Verifier, build_network, explore,
                                         read_queries)


def nta(declaration: str, templates: str, system: str) -> str:
    return (f"<?xml version='1.0' encoding='utf-8'?>\n<nta><declaration>{declaration}</declaration>\n"
            f"{templates}\n<system>{system}</system></nta>\n")


def template(name: str, locations: list, edges: list, init: str, decl: str = "", params: str = "") -> str:
    locs = []
    for loc in locations:
        lid, lname, inv, kind = (tuple(loc) + ("", ""))[:4]
        inv_label = f'<label kind="invariant">{inv}</label>' if inv else ""
        flag = f"<{kind}/>" if kind else ""
        locs.append(f'<location id="{lid}"><name>{lname}</name>{inv_label}{flag}</location>')
    trs = []
    for k, e in enumerate(edges):
        src, dst, labels = e[0], e[1], e[2]
        ctrl = e[3] if len(e) > 3 else True
        lbl = "".join(f'<label kind="{kind}">{text}</label>' for kind, text in labels.items())
        trs.append(f'<transition id="{name}{k}" controllable="{"true" if ctrl else "false"}">'
                   f'<source ref="{src}"/><target ref="{dst}"/>{lbl}</transition>')
    par = f"<parameter>{params}</parameter>" if params else ""
    return (f"<template><name>{name}</name>{par}<declaration>{decl}</declaration>{''.join(locs)}"
            f'<init ref="{init}"/>{"".join(trs)}</template>')


def answers(xml: str, *queries: str, **kw) -> list[str]:
    """Verdicts with the on-the-fly searches, checked against the fixpoints on the whole graph."""
    v = Verifier(xml, Limits(**kw))
    fly = [r.verdict for r in v.run(read_queries(None, queries))]
    v = Verifier(xml, Limits(**kw))
    v.on_the_fly = False
    full = [r.verdict for r in v.run(read_queries(None, queries))]
    if "inconclusive" not in full:
        assert fly == full
    return fly


# a controller must leave A (invariant x <= 3) for B at x >= 2; the environment may jump to Bad at x >= K
def race(k_env: int, ctrl_from: int = 2) -> str:
    t = template("P", [("a", "A", "x &lt;= 3"), ("b", "B"), ("bad", "Bad")],
                 [("a", "b", {"guard": f"x &gt;= {ctrl_from}"}, True),
                  ("a", "bad", {"guard": f"x &gt;= {k_env}"}, False)], "a", decl="clock x;")
    return nta("", t, "system P;")


def test_race_game_and_path_formulas():
    # the environment can strike at x = 3 only: the controller leaves at x = 2
    assert answers(race(3), "E<> P.B", "A[] !P.Bad", "E[] !P.Bad", "control: A[] !P.Bad",
                   "control: A<> P.B", "A<> P.B") == [
        "satisfied", "not satisfied", "satisfied", "satisfied", "satisfied", "not satisfied"]
    # the environment strikes at x = 1, before the controller may move: the game is lost
    assert answers(race(1), "control: A[] !P.Bad", "control: A<> P.B") == ["not satisfied", "not satisfied"]


def test_strategy_under():
    v = Verifier(race(3))
    rs = v.run(read_queries(None, ["strategy safe = control: A[] !P.Bad", "A<> P.B under safe",
                                   "A[] !P.Bad under safe", "E<> P.Bad under safe", "E<> P.A &amp;&amp; P.x == 3"
                                   .replace("&amp;", "&")]))
    assert [r.verdict for r in rs] == ["satisfied", "satisfied", "satisfied", "not satisfied", "satisfied"]
    assert rs[0].strategy == "safe"


def test_digitised_clock_and_ceiling():
    # x counts to its ceiling: the largest constant (7, from the queries) plus one; then the delay loops
    t = template("P", [("a", "A")], [], "a", decl="clock x;")
    xml = nta("", t, "system P;")
    v = Verifier(xml)
    rs = v.run(read_queries(None, ["E<> P.x >= 5", "A[] P.x <= 7", "E[] P.x <= 7"]))
    assert [r.verdict for r in rs] == ["satisfied", "not satisfied", "not satisfied"]
    assert len(v.explore()) == 9  # x = 0..8
    t = template("P", [("a", "A", "x &lt;= 4")], [("a", "a", {"guard": "x &gt;= 4", "assignment": "x = 0"})],
                 "a", decl="clock x;")
    assert answers(nta("", t, "system P;"), "A[] P.x <= 4", "E<> P.x == 4", "A<> P.x == 4") == [
        "satisfied", "satisfied", "satisfied"]


def test_handshake_broadcast_committed_and_select():
    decl = "chan c; broadcast chan b; int n = 0; int got[3];"
    sender = template("S", [("s0", "S0", "", "committed"), ("s1", "S1"), ("s2", "S2")],
                      [("s0", "s1", {"synchronisation": "c!"}), ("s1", "s2", {"synchronisation": "b!"})], "s0")
    # R(i): receives c (only process 1 may: guard), then every receiver whose guard holds takes b
    recv = template("R", [("r0", "R0"), ("r1", "R1"), ("r2", "R2")],
                    [("r0", "r1", {"guard": "i == 1", "synchronisation": "c?", "assignment": "n = n + 10"}),
                     ("r1", "r2", {"select": "k : int[0,2]", "guard": "k != i", "synchronisation": "b?",
                                   "assignment": "got[i] = k + 1"}),
                     ("r0", "r2", {"synchronisation": "b?", "assignment": "n++"})], "r0", params="const int i")
    xml = nta(decl, sender + recv, "R0 = R(0); R1 = R(1); R2 = R(2);\nsystem S, R0, R1, R2;")
    v = Verifier(xml)
    rs = v.run(read_queries(None, [
        "A[] !(R0.R1 || R2.R1)",            # only i == 1 receives c
        "E<> S.S2 && R1.R2 && got[1] == 1", "E<> S.S2 && got[1] == 3", "A[] !(S.S2 && got[1] == 2)",
        "A[] S.S2 imply (R0.R2 && R2.R2 && n == 12)",  # the broadcast takes both others (n++ each)
        "A[] S.S0 imply n == 0",             # committed S0: c! happens before anything else
    ]))
    assert [r.verdict for r in rs] == ["satisfied"] * 6, [r.notes for r in rs]


def test_urgent_location_blocks_time():
    t = template("P", [("a", "A", "", "urgent"), ("b", "B")], [("a", "b", {})], "a", decl="clock x;")
    assert answers(nta("", t, "system P;"), "A[] P.A imply P.x == 0", "E<> P.B && P.x >= 2") == [
        "satisfied", "satisfied"]


@pytest.mark.parametrize("guard, message", [
    ("x &lt; 2", "strict clock constraint"),
    ("x - y &lt;= 2", "outside a simple constraint"),
    ("x &gt;= 1.5", "not an integer"),
])
def test_refused_clock_constraints(guard, message):
    t = template("P", [("a", "A"), ("b", "B")], [("a", "b", {"guard": guard})], "a", decl="clock x, y;")
    with pytest.raises(UnsupportedModel, match=message) as e:
        build_network(nta("", t, "system P;"))
    assert str(e.value).count("\n") == 0 and ":" in str(e.value)


def test_hybrid_clocks_are_abstracted():
    t = template("P", [("a", "A", "x &lt;= 2 &amp;&amp; h' == 3", "")], [("a", "a", {"guard": "x == 2",
                                                                                    "assignment": "x = 0, h = h + 1"})],
                 "a", decl="clock x; hybrid clock h;")
    net = build_network(nta("", t, "system P;"))
    g = explore(net)
    assert len(g) == 3 and g.complete  # x = 0, 1, 2; h is not part of the state


def test_budget_gives_inconclusive_or_early_verdicts():
    t = template("P", [("a", "A")], [("a", "a", {"guard": "n &lt; 1000", "assignment": "n++"})], "a")
    xml = nta("int[0,1000] n;", t, "system P;")
    assert answers(xml, "E<> n == 5", "A[] n &lt; 3".replace("&lt;", "<"), "A[] n >= 0",
                   max_states=50) == ["satisfied", "not satisfied", "inconclusive"]


def test_evaluation_error_aborts_with_one_line():
    t = template("P", [("a", "A")], [("a", "a", {"assignment": "n++"})], "a")
    from commonupproad.uppaal.verify import VerificationAborted
    with pytest.raises(VerificationAborted, match="out of range"):
        answers(nta("int[0,3] n;", t, "system P;"), "A[] n >= 0")


# ------------------------------------------------------------------ brute force on random networks
def _brute_force(nloc: int, edges: list, bound: int) -> set:
    """Reachable (location, x) of a one-clock automaton with integer time, read straight off the edges."""
    seen, work = {(0, 0)}, [(0, 0)]
    while work:
        loc, x = work.pop()
        nxt = []
        for src, dst, lo, reset in edges:
            if src == loc and x >= lo:
                nxt.append((dst, 0 if reset else x))
        nxt.append((loc, min(x + 1, bound + 1)))
        for s in nxt:
            if s not in seen:
                seen.add(s)
                work.append(s)
    return seen


@pytest.mark.parametrize("seed", range(6))
def test_reachability_matches_brute_force(seed):
    import random

    rng = random.Random(seed)
    nloc = 4
    edges = [(rng.randrange(nloc), rng.randrange(nloc), rng.randrange(4), rng.random() < 0.5) for _ in range(5)]
    locs = [(f"l{i}", f"L{i}") for i in range(nloc)]
    es = [(f"l{s}", f"l{d}", {"guard": f"x &gt;= {lo}", **({"assignment": "x = 0"} if r else {})})
          for s, d, lo, r in edges]
    xml = nta("", template("P", locs, es, "l0", decl="clock x;"), "system P;")
    want = _brute_force(nloc, edges, 3)
    queries = [f"E<> P.L{i} && P.x == {v}" for i in range(nloc) for v in range(5)]
    got = answers(xml, *queries)
    expect = ["satisfied" if (i, v) in want else "not satisfied" for i in range(nloc) for v in range(5)]
    assert got == expect


# ------------------------------------------------------------------------------------------- CLI
def run_cli(*args):
    """``commonupproad uppaal verify ARGS`` through the console entry point in this process (the command's
    parsing, error lines and exit codes, without an interpreter start per call)."""
    import contextlib
    import io

    from commonupproad.cli import main

    out, err, code = io.StringIO(), io.StringIO(), 0
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            main(["uppaal", "verify", *args])
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    return subprocess.CompletedProcess(["commonupproad", "uppaal", "verify", *args], code, out.getvalue(),
                                       err.getvalue())


def test_cli_text_json_and_refusals(tmp_path):
    m = tmp_path / "race.xml"
    m.write_text(race(3))
    r = run_cli(str(m), "-q", "control: A[] !P.Bad", "-q", "E<> P.B")
    assert r.returncode == 0, r.stderr
    assert r.stdout.count("-- Formula is satisfied.") == 2 and "States stored" in r.stdout
    r = run_cli(str(m), "-q", "E<> P.B", "--json")
    d = json.loads(r.stdout.splitlines()[0])
    assert {"query", "verdict", "time_s", "states"} <= set(d) and d["verdict"] == "satisfied"
    r = run_cli(str(m), "-q", "E[<=10; 5] (max: x)")  # a statistical estimate: refused
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "estimate" in r.stderr
    bad = tmp_path / "strict.xml"
    bad.write_text(nta("", template("P", [("a", "A"), ("b", "B")], [("a", "b", {"guard": "x &lt; 2"})], "a",
                                    decl="clock x;"), "system P;"))
    r = run_cli(str(bad), "-q", "E<> P.B")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "strict.xml:" in r.stderr
    assert "Traceback" not in r.stderr
    r = run_cli(str(tmp_path / "missing.xml"), "-q", "E<> true")
    assert r.returncode == 2 and "not found" in r.stderr


# ------------------------------------------------------------------------------- minE / maxE by DP
def test_min_expected_cost_by_dp():
    # every time unit costs 'rate' (2 in A, 5 in B); the controller may move A -> B at once, the
    # environment moves B -> A at random with the delay; the goal is t >= 3
    a = template("P", [("a", "A", "c' == 2"), ("b", "B", "c' == 5 &amp;&amp; x &lt;= 1")],
                 [("a", "b", {"assignment": "x = 0"}, True), ("b", "a", {"guard": "x &gt;= 1", "assignment": "c = c + 1"}, False)],
                 "a", decl="clock x;")
    xml = nta("hybrid clock c; clock t;", a, "system P;")
    v = Verifier(xml)
    rs = v.run(read_queries(None, ["strategy lo = minE(c) [<=3] : <> t >= 3",
                                   "strategy hi = maxE(c) [<=3] : <> t >= 3"]))
    assert rs[0].verdict == "satisfied" and rs[0].value == pytest.approx(6.0)  # stay in A: 3 * 2
    # maximum: go to B (5), after one unit the environment must return (+1) to A, go again: 5+1+5+1+5 = 17
    assert rs[1].value == pytest.approx(17.0)


def test_memoised_functions_give_the_same_graph(monkeypatch):
    """Stateless functions are memoised; the explored graph is the same without it."""
    import commonupproad.uppaal.verify.memo as memo

    decl = ("int n = 0; int hits = 0;\n"
            "int f(int a, int &amp;out) { int i; int s = 0; for (i = 0; i &lt; 3; i++) s += a; out = s; return s % 5; }\n"
            "int g(int a) { int o = 0; return f(a, o) + o + n; }\n"     # reads n: not stateless
            "void h() { int o = 0; n = (n + 1 + f(n, o)) % 7; }\n")
    t = template("P", [("a", "A")], [("a", "a", {"guard": "g(n) &gt;= 0", "assignment": "h()"})], "a")
    xml = nta(decl, t, "system P;")
    net = build_network(xml)
    assert net.memoised == ["f_f"]
    g1 = explore(net)
    monkeypatch.setattr(memo, "memoise", lambda ns, scopes: [])
    g2 = explore(build_network(xml))
    assert g1.states == g2.states and g1.succ == g2.succ and len(g1) == 5


# ------------------------------------------------------------ fixpoints against naive iteration
def _naive_safety(succ, p):
    win = list(p)
    changed = True
    while changed:
        changed = False
        for i, out in enumerate(succ):
            if not win[i]:
                continue
            unc_ok = all(win[j] for j, c in out if not c)
            ctrl = [j for j, c in out if c]
            if not unc_ok or (ctrl and not any(win[j] for j in ctrl)):
                win[i] = False
                changed = True
    return win


def _naive_reach(succ, p, q):
    win = list(q)
    changed = True
    while changed:
        changed = False
        for i, out in enumerate(succ):
            if win[i] or not p[i]:
                continue
            unc = [j for j, c in out if not c]
            ctrl = [j for j, c in out if c]
            if all(win[j] for j in unc) and (any(win[j] for j in ctrl) or (not ctrl and unc)):
                win[i] = True
                changed = True
    return win


def _naive_eg(succ, p):
    alive = list(p)
    changed = True
    while changed:
        changed = False
        for i, out in enumerate(succ):
            if alive[i] and out and not any(alive[j] for j, _ in out):
                alive[i] = False
                changed = True
    return alive


@pytest.mark.parametrize("seed", range(30))
def test_fixpoints_match_naive_iteration(seed):
    import random

    from commonupproad.uppaal.verify import graph as G

    rng = random.Random(seed)
    n = rng.randrange(2, 25)
    succ = [[(rng.randrange(n), rng.random() < 0.5) for _ in range(rng.randrange(0, 4))] for _ in range(n)]
    p = [rng.random() < 0.8 for _ in range(n)]
    q = [rng.random() < 0.2 for _ in range(n)]
    win, moves = G.safety_game(succ, p)
    assert win == _naive_safety(succ, p)
    assert all(all(win[succ[i][k][0]] for k in ks) for i, ks in moves.items())
    rwin, rmoves = G.reach_game(succ, p, q)
    assert rwin == _naive_reach(succ, p, q)
    assert G.globally_exists(succ, p) == _naive_eg(succ, p)
    reach = G.reach(succ, q)
    assert reach == [any(True for _ in [0]) and _reaches(succ, i, q) for i in range(n)]


def _reaches(succ, i, q):
    seen, work = {i}, [i]
    while work:
        k = work.pop()
        if q[k]:
            return True
        for j, _ in succ[k]:
            if j not in seen:
                seen.add(j)
                work.append(j)
    return False


def test_memoised_aggregate_references_give_the_same_graph(monkeypatch):
    """A memoised function with struct and nested-array references: a hit writes back what the call
    left in them; the graph equals the one explored without memoisation."""
    import commonupproad.uppaal.verify.memo as memo

    decl = ("typedef struct { int x; int y[2]; } P;\n"
            "int n = 0;\n"
            "int f(const P p, P &amp;out, int &amp;grid[2][2], int &amp;k) { int i; int s = 0;\n"
            "  for (i = 0; i &lt; 2; i++) { s += p.y[i] * grid[i][1] + p.x; grid[i][0] = s % 3; }\n"
            "  out.x = s % 4; out.y[1] = grid[1][0]; k = k + 1; return s % 5; }\n"
            "void h() { P p = {1, {2, 3}}; P o; int g[2][2] = {{0, 1}, {2, 3}}; int k = 0; int r, j;\n"
            "  for (j = 0; j &lt; 2; j++) { p.x = n; o.x = 0; o.y[1] = 0; g[0][0] = 0; g[1][0] = 2; k = 0;\n"
            "    r = f(p, o, g, k); r = r + o.x + o.y[1] + g[0][0] + g[1][0] + k; }\n"
            "  n = (n + r) % 6; }\n")
    t = template("P", [("a", "A")], [("a", "a", {"assignment": "h()"})], "a")
    xml = nta(decl, t, "system P;")
    net = build_network(xml)
    assert "f_f" in net.memoised
    g1 = explore(net)
    assert 0 < len(net.ns["f_f"].table) < 2 * len(g1)  # the second call of each state was a hit
    monkeypatch.setattr(memo, "memoise", lambda ns, scopes: [])
    g2 = explore(build_network(xml))
    assert g1.states == g2.states and g1.succ == g2.succ and len(g1) > 2
