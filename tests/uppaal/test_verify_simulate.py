"""``simulate [<=T; N] {...}`` on a network: every run replayed against a hand reading of the automaton,
the choice spread over delays and edges, verifyta's trace lines, JSON, and one-line refusals."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from commonupproad.uppaal.verify import Verifier, read_queries
from commonupproad.uppaal.verify.simulate import simulate_network

from test_verify import nta, race, template

# P: A (x <= 3) --x >= 1, n++, x = 0--> B --x >= 2--> A ; B has no invariant
PINGPONG = nta("int n = 0; clock x;", template(
    "P", [("a", "A", "x &lt;= 3"), ("b", "B")],
    [("a", "b", {"guard": "x &gt;= 1", "assignment": "n = n + 1, x = 0"}, True),
     ("b", "a", {"guard": "x &gt;= 2"}, False)], "a"), "system P;")


def _simulate(xml: str, query: str, seed: int = 0):
    v = Verifier(xml, seed=seed)
    (r,) = v.run(read_queries(None, [query]))
    return r


def _before(points, t):
    at = [v for tt, v in points if tt == t]
    if at:
        return at[0]
    return [v for tt, v in points if tt < t][-1]


def _after(points, t):
    return [v for tt, v in points if tt <= t][-1]


def _moves(state, k: int) -> set:
    """The states PINGPONG reaches from ``state`` by 1 .. k discrete moves (no delay), read by hand."""
    out, frontier = set(), {state}
    for _ in range(k):
        nxt = set()
        for a, x, n in frontier:
            if a and x >= 1:
                nxt.add((0, 0, n + 1))
            if not a and x >= 2:
                nxt.add((1, x, n))
        out |= nxt
        frontier = nxt
    return out


def test_every_run_is_a_run_of_the_automaton():
    r = _simulate(PINGPONG, "simulate [<=30; 40] {P.A, x, n}")
    assert r.verdict == "satisfied"
    loc, clock, count = r.trace["runs"]
    jumps = 0
    for run, (pa, px, pn) in enumerate(zip(loc, clock, count)):
        end = r.trace["end"][run]
        assert r.trace["ended"][run] == "bound" and end == 30  # P never deadlocks
        for pts in (pa, px, pn):
            assert pts[0][0] == 0 and pts[-1][0] == end
            assert all(a[0] <= b[0] for a, b in zip(pts, pts[1:]))
        assert (_after(pa, 0), _after(px, 0), _after(pn, 0)) == (1, 0, 0)
        for t in range(end + 1):
            a0, x0, n0 = _before(pa, t), _before(px, t), _before(pn, t)
            a1, x1, n1 = _after(pa, t), _after(px, t), _after(pn, t)
            if (a0, x0, n0) != (a1, x1, n1):  # discrete moves at t (B -> A -> B may happen at once)
                jumps += 1
                assert (a1, x1, n1) in _moves((a0, x0, n0), 3), (run, t)
            if a1:
                assert x1 <= 3  # the invariant
            if t < end:  # a delay of one unit: the clock grows, nothing else changes
                assert (_before(pa, t + 1), _before(px, t + 1), _before(pn, t + 1)) == (a1, x1 + 1, n1)
    assert jumps >= 40  # A's invariant forces the move to B in every run


def test_the_choice_spreads_over_delays_and_edges_and_follows_the_seed():
    r = _simulate(PINGPONG, "simulate [<=30; 40] {n}")
    finals = [pts[-1][1] for pts in r.trace["runs"][0]]
    assert len(set(finals)) >= 3  # different delays give different numbers of rounds
    # the first move A -> B happens at x uniform over 1..3: each seen
    firsts = {next(t for t, v in pts if v == 1) for pts in r.trace["runs"][0]}
    assert firsts == {1, 2, 3}
    assert _simulate(PINGPONG, "simulate [<=30; 40] {n}").trace["text"] == r.trace["text"]
    assert _simulate(PINGPONG, "simulate [<=30; 40] {n}", seed=1).trace["text"] != r.trace["text"]


def test_deadlock_urgent_and_the_clock_ceiling():
    # A (x <= 2) with no edge: every run stops at time 2 (a time-lock)
    stuck = nta("clock x;", template("P", [("a", "A", "x &lt;= 2")], [], "a"), "system P;")
    r = _simulate(stuck, "simulate [<=10; 3] {x}")
    assert r.trace["ended"] == ["deadlock"] * 3 and r.trace["end"] == [2] * 3
    assert r.trace["runs"][0][0] == [[0, 0], [1, 1], [2, 2]]
    # U is urgent: its edge is taken at once; the clock then counts beyond the model's constants up to T
    urgent = nta("clock x;", template("P", [("u", "U", "", "urgent"), ("b", "B")], [("u", "b", {})], "u"),
                 "system P;")
    r = _simulate(urgent, "simulate [<=7; 2] {P.B, x}")
    for pts in r.trace["runs"][0]:
        assert pts[:2] == [[0, 0], [0, 1]]
    for pts in r.trace["runs"][1]:
        assert pts[-1] == [7, 7]


def test_under_a_strategy_the_runs_stay_safe():
    # the environment may strike at x = 3; the safety strategy leaves at x = 2 (test_verify.race)
    free = _simulate(race(3), "simulate [<=6; 60] {P.Bad}")
    assert any(pts[-1][1] == 1 for pts in free.trace["runs"][0])  # unguided, some runs are struck
    v = Verifier(race(3))
    rs = v.run(read_queries(None, ["strategy S = control: A[] !P.Bad", "simulate [<=6; 60] {P.Bad, P.B} under S"]))
    assert rs[0].verdict == "satisfied" and rs[1].verdict == "satisfied", rs[1].notes
    bad, b = rs[1].trace["runs"]
    assert all(pts[-1][1] == 0 for pts in bad) and all(pts[-1][1] == 1 for pts in b)
    assert all(next(t for t, v in pts if v == 1) == 2 for pts in b)  # it leaves exactly at x = 2


def test_simulate_network_restores_the_clock_ceiling():
    from commonupproad.uppaal.verify import build_network

    net = build_network(PINGPONG)
    before = net.clock_bound
    runs = simulate_network(net, [lambda s: s[0]], 50, 2)
    assert net.clock_bound == before and len(runs) == 2


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "commonupproad.cli", "uppaal", "verify", *args],
                          capture_output=True, text=True, timeout=300)


def test_cli_prints_the_runs_as_verifyta(tmp_path):
    m = tmp_path / "pingpong.xml"
    m.write_text(PINGPONG)
    r = run_cli(str(m), "-q", "simulate [<=10; 3] {x, n}", "-q", "E<> n == 2")
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    i = lines.index("x:")
    assert [ln.split(":")[0] for ln in lines[i + 1:i + 4]] == ["[0]", "[1]", "[2]"]
    assert lines[i + 1].startswith("[0]: (0,0) ") and lines[i + 4] == "n:"
    from commonupproad.uppaal.verifyta import parse_output

    (parsed,) = parse_output(r.stdout)  # verifyta's own output reader takes it
    assert parsed.formulas[0].verdict and len(parsed.formulas[0].traces["x"]) == 3
    assert len(parsed.formulas[0].traces["n"]) == 3
    r = run_cli(str(m), "-q", "simulate [<=10; 3] {x, n}", "--json", "--seed", "4")
    d = json.loads(r.stdout.splitlines()[0])
    assert {"query", "verdict", "time_s", "states", "notes"} <= set(d) and d["verdict"] == "satisfied"
    assert len(d["trace"]["runs"]) == 2 and len(d["trace"]["runs"][0]) == 3


@pytest.mark.parametrize("query,word", [
    ("simulate [<=n; 2] {x}", "constant"),
    ("simulate [<=10; 0] {x}", "at least one run"),
    ("simulate [<=10; 2] {x} under S", "no strategy named 'S'"),
    ("simulate [<=10; 2] {x < 2}", "strict"),
    ("simulate [<=10; 2] {x +}", "1:"),
])
def test_cli_refusals_are_one_line(tmp_path, query, word):
    m = tmp_path / "pingpong.xml"
    m.write_text(PINGPONG)
    r = run_cli(str(m), "-q", query)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and word in r.stderr, r.stderr
    assert "Traceback" not in r.stderr


def test_a_hybrid_clock_is_integrated_along_the_runs():
    # c grows at rate 2 in A and 5 in B; the move B -> A adds 1 (test_verify's minE model)
    a = template("P", [("a", "A", "c' == 2"), ("b", "B", "c' == 5 &amp;&amp; x &lt;= 1")],
                 [("a", "b", {"assignment": "x = 0"}, True),
                  ("b", "a", {"guard": "x &gt;= 1", "assignment": "c = c + 1"}, False)], "a", decl="clock x;")
    xml = nta("hybrid clock c; clock t;", a, "system P;")
    r = _simulate(xml, "simulate [<=8; 30] {c, P.B}")
    assert r.verdict == "satisfied", r.notes
    for pc, pb in zip(*r.trace["runs"]):
        want, returns = 0.0, 0
        for t in range(9):
            if t:
                want += 5 if _after(pb, t - 1) else 2  # the rate of the unit's start
            assert _before(pc, t) == pytest.approx(want + returns)
            if _before(pb, t) and not _after(pb, t):  # B -> A at t adds 1
                returns += 1
            elif _before(pb, t) and _after(pb, t) and _before(pc, t) != _after(pc, t):  # B -> A -> B at t
                returns += 1
            assert _after(pc, t) == pytest.approx(want + returns)
    two = nta("hybrid clock c, d;", template("P", [("a", "A", "c' == 1 &amp;&amp; d' == 2")], [], "a"), "system P;")
    r = _simulate(two, "simulate [<=3; 1] {c, d}")
    assert r.verdict == "unsupported" and "one hybrid clock" in r.notes[0]


def test_refusals_point_at_line_and_column(tmp_path):
    m = tmp_path / "pingpong.xml"
    m.write_text(PINGPONG)
    q = tmp_path / "q.q"
    q.write_text("E<> n == 1\n\nE<> (n == 1 &&\n  x < 2)\nE[<=3; 4] (max: n)\nsimulate [<=3; 1] {n, foo}\n")
    r = run_cli(str(m), str(q))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.strip().splitlines() == [
        "error: q.q:4:5: strict clock constraint '<' in a query: integer-time verification is exact only for "
        "closed constraints (<=, >=, ==)",
        "error: q.q:5:1: E[<=T; N] (max: ...): statistical (SMC) estimates are not answered by symbolic "
        "verification",
        "error: q.q:6:23: undeclared identifier 'foo'"]
