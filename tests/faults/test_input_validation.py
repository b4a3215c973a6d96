"""Hostile input: every numeric field of a scenario mutated, deep queries, UPPAAL code and strategies,
bad options and special files. Each must give one clean line and exit 2, or the unmutated verdict."""
from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).parent))
from scenario_mutations import (HOSTILE_VALUES, NON_FINITE_OR_HUGE, classify, mutate, mutate_by_tree,  # noqa: E402
                                numeric_fields, query_args, run_cli, sample_fields, verdicts)

SHARED_SMALL = "ZAM_Over-1_1.xml"


def _corpus(path: Path, tmp: Path, per_kind: int):
    reference = run_cli(query_args(path))
    assert reference.code == 0, reference.stderr
    ref = verdicts(reference)
    counts: dict[str, int] = {}
    bad = []
    for f in sample_fields(numeric_fields(path), per_kind):
        for value in HOSTILE_VALUES:
            out = run_cli(query_args(mutate(path, f, value, tmp / "mutant.xml")))
            kind = classify(f, value, out, ref)
            counts[kind] = counts.get(kind, 0) + 1
            if kind in ("internal", "verdict_change", "unclean_error"):
                bad.append((kind, f.kind, f.owner, value, out.code, out.stderr.strip()[:200]))
    return counts, bad


def test_mutated_demo_gives_exit_2_or_the_same_verdict(demo_dir, tmp_path):
    counts, bad = _corpus(demo_dir["overtake"], tmp_path, per_kind=2)
    assert not bad, bad
    assert counts["clean_error"] > 100 and counts.get("unchanged", 0) > 10, counts


@pytest.mark.slow
def test_mutated_shared_scenario_gives_exit_2_or_the_same_verdict(shared_dir, tmp_path):
    path = shared_dir / "scenarios" / "paper" / SHARED_SMALL
    counts, bad = _corpus(path, tmp_path, per_kind=1)
    assert not bad, bad
    assert counts["clean_error"] > 20, counts


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(index=st.integers(0, 10_000), value=st.sampled_from(NON_FINITE_OR_HUGE + ("-0.0", "1e7", "-1e300")))
def test_any_numeric_field_rejects_non_finite_values(demo_dir, tmp_path, index, value):
    from commonupproad.scenario import load_task
    from commonupproad.errors import InputError

    fields = numeric_fields(demo_dir["overtake"])
    f = fields[index % len(fields)]
    mutant = mutate(demo_dir["overtake"], f, value, tmp_path / f"m{index}.xml")
    plain = mutate_by_tree(demo_dir["overtake"], f, value, tmp_path / f"t{index}.xml")
    assert mutant.read_bytes() == plain.read_bytes()  # the once-serialized document is the parsed-and-written one
    if value in NON_FINITE_OR_HUGE or value == "-1e300":
        with pytest.raises(InputError) as err:
            load_task(mutant)
        assert value in str(err.value) or value.lstrip("-") in str(err.value)
    else:
        try:
            load_task(mutant)
        except InputError as exc:  # a legal number may still violate a sign or range rule
            assert "\n" not in str(exc)


def _scenario_text(demo_dir) -> str:
    return Path(demo_dir["overtake"]).read_text()


def test_duplicate_lanelet_id_and_dangling_successor(demo_dir, tmp_path):
    from commonupproad.errors import InputError
    from commonupproad.scenario import load_task
    import xml.etree.ElementTree as ET

    tree = ET.parse(demo_dir["overtake"])
    root = tree.getroot()
    lanelets = root.findall("lanelet")
    lanelets[1].set("id", lanelets[0].get("id"))
    tree.write(tmp_path / "dup.xml")
    with pytest.raises(InputError, match="duplicate id"):
        load_task(tmp_path / "dup.xml")
    tree = ET.parse(demo_dir["overtake"])
    ll = tree.getroot().find("lanelet")
    ET.SubElement(ll, "successor").set("ref", "987654")
    tree.write(tmp_path / "dangling.xml")
    with pytest.raises(InputError, match="successor 987654 is not a lanelet"):
        load_task(tmp_path / "dangling.xml")


def test_zero_dt_is_refused(demo_dir, tmp_path):
    text = _scenario_text(demo_dir)
    for dt in ("0", "-0.1", "nan", "1e308"):
        p = tmp_path / "dt.xml"
        p.write_text(text.replace('timeStepSize="0.1"', f'timeStepSize="{dt}"'))
        out = run_cli(query_args(p))
        assert out.clean_error and "timeStepSize" in out.stderr, (dt, out)


@pytest.mark.parametrize("args, message", [
    (["--commit-steps", "0"], "--commit-steps"),
    (["--stage-horizon", "0"], "stage horizon"),
    (["--brake", "nan"], "--brake"),
    (["--accelerations", "1e308"], "--accelerations"),
    (["--horizon", "1000000000"], "time steps"),
    (["--time-limit", "nan"], "--time-limit"),
    (["--margin", "nan"], "safety margin"),
    (["--state-budget", "0"], "--state-budget"),
])
def test_bad_plan_options_give_one_line_and_write_nothing(tmp_path, args, message):
    out_dir = tmp_path / "out"
    out = run_cli(["plan", "--demo", "--out", str(out_dir), "--quiet", *args])
    assert out.clean_error and message in out.stderr, out
    assert not out_dir.exists() or not any(out_dir.iterdir())


@pytest.mark.parametrize("query", [
    "E<> " + "(" * 80 + "x > 1" + ")" * 80,
    "E<> " + "!" * 200 + "collide()",
    "E<> " + " + ".join(["x"] * 3000) + " > 1",
    "E<> x/0 > 1",
    "E<> x % (3 - 3) > 1",
    "E<> x > 1e999",
])
def test_hostile_queries_give_one_line(query):
    out = run_cli(["query", "--demo-name", "overtake", "--preset", "paper", "--horizon", "2", "-q", query])
    assert out.clean_error, out


@settings(max_examples=40, deadline=None)
@given(st.text(alphabet="()!-+*/%<>=&|?:xyv0123456789.eE[] AEcontrolmaxunder", max_size=300))
def test_query_parser_never_fails_internally(text):
    from commonupproad.errors import InputError
    from commonupproad.query import parse_query

    try:
        parse_query(text)
    except InputError as exc:
        assert str(exc)


@settings(max_examples=40, deadline=None)
@given(st.text(alphabet="(){}[];=+-*/!<>&|?:,intdoublevoidreturnifelsexyz0123456789 \n", max_size=400))
def test_uppaal_parser_never_fails_internally(text):
    from commonupproad.uppaal.lang.parser import ParseError, parse_declarations

    try:
        parse_declarations(text)
    except ParseError as exc:
        assert exc.message


def test_deep_uppaal_code_is_a_syntax_error():
    from commonupproad.uppaal.lang.parser import ParseError, parse_declarations, parse_expression

    for text in ["(" * 200 + "1" + ")" * 200, "+".join(["1"] * 3000), "a = " * 500 + "1"]:
        with pytest.raises(ParseError, match="nesting deeper than"):
            parse_expression(text)
    with pytest.raises(ParseError, match="statement nesting deeper than"):
        parse_declarations("int g; void f() " + "{" * 400 + "g = 1;" + "}" * 400)


def _strategy_doc(tree) -> dict:
    return {"version": 1.0, "type": "state->regressor", "representation": "map", "actions": {"0": "a", "1": "b"},
            "statevars": ["s"], "pointvars": ["p"],
            "regressors": {"(0)": {"type": "act->point->val", "representation": "simpletree", "minimize": 1,
                                  "regressor": {"0": tree, "1": 1.0}}}}


def test_deep_and_nan_strategy_files(tmp_path):
    from commonupproad.errors import InputError
    from commonupproad.strategy import QTree

    node = 0.0
    for _ in range(900):
        node = {"var": 0, "bound": 1.0, "low": node, "high": 2.0}
    deep = tmp_path / "deep.json"
    deep.write_text(json.dumps(_strategy_doc(node)))
    with pytest.raises(InputError, match="nesting deeper than"):
        QTree.load(deep)
    nan = tmp_path / "nan.json"
    nan.write_text(json.dumps(_strategy_doc({"var": 0, "bound": 1.0, "low": 0.0, "high": 2.0}))
                   .replace('"bound": 1.0', '"bound": NaN'))
    with pytest.raises(InputError):
        QTree.load(nan)
    big = tmp_path / "big.json"
    big.write_text(json.dumps(_strategy_doc({"var": 0, "bound": 1.0, "low": 0.0, "high": 2.0}))
                   .replace('"bound": 1.0', '"bound": 1e999'))
    with pytest.raises(InputError, match="finite"):
        QTree.load(big)
    qt = QTree.from_dict(_strategy_doc({"var": 0, "bound": 1.0, "low": 0.0, "high": 2.0}))
    actions, _ = qt.predict(np.array([[0, 0.5], [0, np.nan], [0, 5.0]]))
    assert actions.tolist() == [0, -1, 1]
    assert np.isnan(qt.predict_qs(np.array([0, np.nan]))).all()


@settings(max_examples=40, deadline=None)
@given(st.recursive(st.one_of(st.floats(allow_nan=True), st.integers(), st.text(max_size=3), st.none()),
                    lambda c: st.one_of(st.lists(c, max_size=3), st.dictionaries(st.text(max_size=5), c, max_size=3)),
                    max_leaves=12))
def test_random_strategy_documents_fail_cleanly(doc):
    from commonupproad.errors import InputError
    from commonupproad.strategy.io import loads_strategy

    text = json.dumps({"version": 1, "type": "state->regressor", "representation": "map", "regressors": doc})
    try:
        loads_strategy(text)
    except InputError as exc:
        assert "\n" not in str(exc)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this platform")
def test_fifo_query_and_strategy_files_are_refused(tmp_path):
    from commonupproad.errors import InputError
    from commonupproad.strategy import QTree

    fifo = tmp_path / "q.fifo"
    os.mkfifo(fifo)
    out = run_cli(["query", "--demo-name", "overtake", "--preset", "paper", "--horizon", "2", "--queries", str(fifo)])
    assert out.clean_error and "not a regular file" in out.stderr
    with pytest.raises(InputError, match="not a regular file"):
        QTree.load(fifo)


def test_info_json_is_strict_json(demo_dir):
    out = run_cli(["info", str(demo_dir["overtake"]), "--json"])
    assert out.code == 0

    def refuse(constant):
        raise ValueError(constant)

    json.loads(out.stdout, parse_constant=refuse)


def test_convert_to_a_directory_is_refused(tmp_path):
    d = tmp_path / "model.xml"
    d.mkdir()
    out = run_cli(["convert", "--demo-name", "overtake", "--out", str(d)])
    assert out.clean_error and "is a directory" in out.stderr


def test_damaged_experiments_cache_entry_is_recomputed(tmp_path, demo_dir):
    from commonupproad.experiments.cache import ResultCache

    cache = ResultCache(tmp_path)
    settings = {"a": 1}
    p = cache.store("exp1", demo_dir["overtake"], settings, {"x": 1})
    assert cache.load("exp1", demo_dir["overtake"], settings)["x"] == 1
    for damage in ("[1, 2]", "{", '"text"', "null", "{" * 5000):
        p.write_text(damage)
        assert cache.load("exp1", demo_dir["overtake"], settings) is None


@pytest.mark.parametrize("seed", ["-1", "9223372036854775808", "1.5"])
def test_a_seed_outside_the_64_bit_range_is_one_line_and_exit_2(seed):
    for args in (["query", "--demo-name", "tjunction", "--seed", seed, "simulate[<=2;1]{speed}"],
                 ["uppaal", "verify", "model.xml", "-q", "E<> true", "--seed", seed]):
        r = run_cli(args)
        assert r.code == 2, (args, r)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and "--seed" in lines[0] and not r.stdout.strip(), (args, r)


def test_a_negative_seed_is_refused_by_the_python_api():
    from commonupproad.engine.learn import LearningOptions
    from commonupproad.errors import InputError
    from commonupproad.query.model import Model

    with pytest.raises(InputError, match="seed"):
        LearningOptions(seed=-1).validate()
    with pytest.raises(InputError, match="seed"):
        Model(game=None, seed=-1)
    assert LearningOptions(seed=2 ** 63 - 1).validate().seed == 2 ** 63 - 1
