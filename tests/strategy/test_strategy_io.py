"""UPPAAL strategy JSON: loading the shared files, validation errors naming the JSON path, round trips."""
from __future__ import annotations

import copy
import json

import pytest
from strategy_cases import SHARED_NAMES, authored_strategy, shared_strategy

from commonupproad.errors import InputError
from commonupproad.strategy import (
    DecisionTree,
    QTree,
    StrategyFileError,
    dumps_strategy,
    format_key,
    load_strategy,
    loads_strategy,
    parse_key,
    save_strategy,
    validate_strategy,
)


@pytest.mark.parametrize("name", SHARED_NAMES)
def test_shared_file_loads(shared_dir, name):
    path = shared_strategy(shared_dir, name)
    doc = load_strategy(path)
    assert doc == json.loads(path.read_text())
    qt = QTree.load(path)
    assert qt.actions[-1] == "WAIT"
    assert len(qt.pointvars) >= 2 and qt.keys
    assert qt.source == str(path)


@pytest.mark.parametrize("name", SHARED_NAMES)
def test_shared_round_trip(shared_dir, tmp_path, name):
    path = shared_strategy(shared_dir, name)
    original = json.loads(path.read_text())
    out = tmp_path / f"{name}.json"
    QTree.load(path).save(out)
    again = json.loads(out.read_text())
    # exact content: same keys in the same order, same numbers with the same types
    assert json.dumps(again) == json.dumps(original)
    assert load_strategy(out) == original


def test_authored_round_trip(tmp_path):
    doc = authored_strategy()
    out = tmp_path / "authored.json"
    save_strategy(doc, out)
    assert json.dumps(load_strategy(out)) == json.dumps(doc)
    assert json.dumps(loads_strategy(dumps_strategy(doc))) == json.dumps(doc)
    assert json.dumps(QTree.from_dict(doc).to_dict()) == json.dumps(doc)
    # int and float bounds and "inf" strings survive as written
    text = out.read_text()
    assert '"bound": 1,' in text and '"bound": 1.0,' in text and '"inf"' in text and '"-inf"' in text


def test_qtree_copies_its_document():
    doc = authored_strategy()
    qt = QTree.from_dict(doc)
    doc["regressors"]["(0,1)"]["regressor"]["0"]["low"] = 100
    assert qt.to_dict()["regressors"]["(0,1)"]["regressor"]["0"]["low"] == 5


def test_keys():
    assert parse_key("(1)") == (1,)
    assert parse_key("(4,0)") == (4, 0)
    assert parse_key("( -2 , 3 )") == (-2, 3)
    assert format_key((4, 0)) == "(4,0)"
    for bad in ("1", "()", "(a)", "(1,)", "(1.5)"):
        with pytest.raises(ValueError):
            parse_key(bad)


def _at(doc, *path):
    for part in path:
        doc = doc[part]
    return doc


R01 = 'regressors["(0,1)"]'

# (id, mutation, expected JSON path, expected words of the detail)
MUTATIONS = [
    ("var-type", lambda d: _at(d, "regressors", "(0,1)", "regressor", "0", "high").__setitem__("var", "1"),
     f'{R01}.regressor["0"].high.var', "expected an integer"),
    ("var-bool", lambda d: _at(d, "regressors", "(0,1)", "regressor", "0", "high").__setitem__("var", True),
     f'{R01}.regressor["0"].high.var', "expected an integer"),
    ("var-range", lambda d: _at(d, "regressors", "(0,1)", "regressor", "0", "high").__setitem__("var", 2),
     f'{R01}.regressor["0"].high.var', "out of range"),
    ("var-negative", lambda d: _at(d, "regressors", "(0,1)", "regressor", "2").__setitem__("var", -1),
     f'{R01}.regressor["2"].var', "out of range"),
    ("bound-type", lambda d: _at(d, "regressors", "(0,1)", "regressor", "0", "high").__setitem__("bound", "x"),
     f'{R01}.regressor["0"].high.bound', "expected a finite number"),
    ("bound-inf", lambda d: _at(d, "regressors", "(0,1)", "regressor", "0").__setitem__("bound", "inf"),
     f'{R01}.regressor["0"].bound', "expected a finite number"),
    ("missing-low", lambda d: _at(d, "regressors", "(0,1)", "regressor", "0", "high").pop("low"),
     f'{R01}.regressor["0"].high.low', "missing"),
    ("missing-var", lambda d: _at(d, "regressors", "(0,1)", "regressor", "2", "high").pop("var"),
     f'{R01}.regressor["2"].high.var', "missing"),
    ("leaf-string", lambda d: _at(d, "regressors", "(0,1)", "regressor", "2", "high").__setitem__("high", "infinity"),
     f'{R01}.regressor["2"].high.high', 'expected a number, "inf"'),
    ("leaf-null", lambda d: _at(d, "regressors", "(0,1)", "regressor", "0").__setitem__("low", None),
     f'{R01}.regressor["0"].low', "expected a number"),
    ("leaf-list", lambda d: _at(d, "regressors", "(2,0)", "regressor").__setitem__("1", [1]),
     'regressors["(2,0)"].regressor["1"]', "expected a number"),
    ("minimize-2", lambda d: _at(d, "regressors", "(0,1)").__setitem__("minimize", 2),
     f"{R01}.minimize", "expected 0 or 1"),
    ("minimize-missing", lambda d: _at(d, "regressors", "(2,0)").pop("minimize"),
     'regressors["(2,0)"].minimize', "missing"),
    ("regressor-type", lambda d: _at(d, "regressors", "(0,1)").__setitem__("type", "act->val"),
     f"{R01}.type", 'expected "act->point->val"'),
    ("regressor-repr", lambda d: _at(d, "regressors", "(2,0)").__setitem__("representation", "tree"),
     'regressors["(2,0)"].representation', 'expected "simpletree"'),
    ("regressor-trees", lambda d: _at(d, "regressors", "(2,0)").__setitem__("regressor", [1]),
     'regressors["(2,0)"].regressor', "expected an object"),
    ("unknown-action", lambda d: _at(d, "regressors", "(0,1)", "regressor").__setitem__("7", 1.0),
     f'{R01}.regressor["7"]', "unknown action id"),
    ("action-id-text", lambda d: _at(d, "regressors", "(0,1)", "regressor").__setitem__("x", 1.0),
     f'{R01}.regressor["x"]', "expected an action id"),
    ("top-type", lambda d: d.__setitem__("type", "state->action"), "type", 'expected "state->regressor"'),
    ("top-repr", lambda d: d.__setitem__("representation", "list"), "representation", 'expected "map"'),
    ("version", lambda d: d.__setitem__("version", "1.0"), "version", "expected a number"),
    ("no-regressors", lambda d: d.pop("regressors"), "regressors", "missing"),
    ("no-actions", lambda d: d.pop("actions"), "actions", "missing"),
    ("actions-list", lambda d: d.__setitem__("actions", ["a"]), "actions", "expected an object"),
    ("action-name", lambda d: d["actions"].__setitem__("1", 3), 'actions["1"]', "expected a string"),
    ("action-id", lambda d: d["actions"].__setitem__("one", "x"), 'actions["one"]', "expected an action id"),
    ("statevars", lambda d: d.__setitem__("statevars", "P.mode"), "statevars", "expected a list"),
    ("pointvar-name", lambda d: d["pointvars"].__setitem__(1, 7), "pointvars[1]", "expected a string"),
    ("location-name", lambda d: d["locationnames"]["P.location"].__setitem__("0", 0),
     'locationnames["P.location"]["0"]', "expected a string"),
    ("key-text", lambda d: d["regressors"].__setitem__("(a)", d["regressors"].pop("(2,0)")),
     'regressors["(a)"]', 'expected a key like "(1)"'),
    ("key-arity", lambda d: d["regressors"].__setitem__("(2)", d["regressors"].pop("(2,0)")),
     'regressors["(2)"]', "key has 1 values but there are 2 statevars"),
    ("regressor-null", lambda d: d["regressors"].__setitem__("(2,0)", None),
     'regressors["(2,0)"]', "expected an object"),
]


@pytest.mark.parametrize("mutate,path,detail", [m[1:] for m in MUTATIONS], ids=[m[0] for m in MUTATIONS])
def test_malformed_names_json_path(tmp_path, mutate, path, detail):
    doc = authored_strategy()
    mutate(doc)
    with pytest.raises(StrategyFileError) as info:
        validate_strategy(doc)
    assert info.value.json_path == path
    assert str(info.value) == f"{path}: {info.value.detail}"
    assert detail in info.value.detail
    # from a file: the message is one line, names the file, then the JSON path
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    with pytest.raises(StrategyFileError) as info:
        QTree.load(bad)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{bad}: {path}: ")
    assert isinstance(info.value, InputError)


def test_root_not_an_object():
    with pytest.raises(StrategyFileError, match=r"^\(root\): expected an object"):
        validate_strategy([1, 2])


def test_no_statevars_means_one_regressor():
    doc = authored_strategy()
    doc["statevars"] = []
    doc["regressors"] = {"(1)": doc["regressors"]["(0,1)"], "(2)": doc["regressors"]["(2,0)"]}
    with pytest.raises(StrategyFileError, match="2 regressors but no statevars"):
        validate_strategy(doc)
    del doc["regressors"]["(2)"]
    assert QTree.from_dict(doc).keys == [(1,)]


def test_shared_file_fault_named(shared_dir, tmp_path):
    """A wrong type deep in the shared traffic-light strategy file is named by its JSON path."""
    doc = load_strategy(shared_strategy(shared_dir, "traffic_light"))
    doc = copy.deepcopy(doc)
    doc["regressors"]["(3)"]["regressor"]["0"]["low"]["var"] = "3"
    bad = tmp_path / "traffic.json"
    bad.write_text(json.dumps(doc))
    with pytest.raises(StrategyFileError) as info:
        load_strategy(bad)
    assert str(info.value) == f'{bad}: regressors["(3)"].regressor["0"].low.var: expected an integer, got a string'


@pytest.mark.parametrize("text,words", [
    ("{", "not JSON"),
    ("", "not JSON"),
    ('{"version": NaN}', "not JSON"),
    ("[1, 2", "not JSON"),
])
def test_not_json(tmp_path, text, words):
    bad = tmp_path / "bad.json"
    bad.write_text(text)
    with pytest.raises(StrategyFileError, match=words) as info:
        load_strategy(bad)
    assert str(info.value).startswith(f"{bad}: not JSON")
    assert "\n" not in str(info.value)


def test_missing_file(tmp_path):
    with pytest.raises(StrategyFileError, match="no such file"):
        load_strategy(tmp_path / "absent.json")
    with pytest.raises(StrategyFileError, match="no such file"):
        QTree.load(tmp_path / "absent.json")
    with pytest.raises(StrategyFileError, match="no such file"):
        DecisionTree.load(tmp_path / "absent.json")


def test_decision_tree_file_errors(tmp_path):
    tree = QTree.from_dict(authored_strategy()).to_decision_tree()
    good = tree.to_dict()
    cases = [
        (lambda d: d.__setitem__("format", "x"), "format"),
        (lambda d: d.pop("nodes"), "nodes"),
        (lambda d: d["nodes"]["left"].__setitem__(0, 0), "nodes.left[0]"),
        (lambda d: d["nodes"]["left"].__setitem__(0, 10 ** 6), "nodes.left[0]"),
        (lambda d: d["nodes"]["feature"].__setitem__(0, 9), "nodes.feature[0]"),
        (lambda d: d["nodes"]["threshold"].__setitem__(0, "a"), "nodes.threshold[0]"),
        (lambda d: d["nodes"]["action"].__setitem__(0, 1.5), "nodes.action[0]"),
        (lambda d: d["nodes"]["right"].pop(), "nodes.right"),
        (lambda d: d.__setitem__("integer_dims", 9), "integer_dims"),
        (lambda d: d.__setitem__("feature_names", ["a"]), "feature_names"),
    ]
    for mutate, path in cases:
        doc = copy.deepcopy(good)
        mutate(doc)
        bad = tmp_path / "tree.json"
        bad.write_text(json.dumps(doc))
        with pytest.raises(StrategyFileError) as info:
            DecisionTree.load(bad)
        assert info.value.json_path == path, (path, str(info.value))
        assert str(info.value).startswith(f"{bad}: {path}: ")
    bad.write_text("{")
    with pytest.raises(StrategyFileError, match="not JSON"):
        DecisionTree.load(bad)
