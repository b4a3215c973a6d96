"""QTree -> DecisionTree: exact agreement (raw, minimised, compacted), files and code exports."""
from __future__ import annotations

import math
import shutil
import subprocess

import numpy as np
import pytest
from strategy_cases import (
    SHARED_NAMES,
    authored_grid,
    authored_strategy,
    box_centres,
    leaf_centres,
    ref_predict,
    sample_observations,
    shared_strategy,
)

from commonupproad.strategy import DecisionTree, QTree, load_strategy
from commonupproad.strategy import export as export_module

N_SAMPLES = 10_000


#: cartpole (390 kB, the largest shared strategy) is converted in the slow tests; the default run converts the others
CONVERTED = [pytest.param(n, marks=pytest.mark.slow) if n == "cartpole" else n for n in SHARED_NAMES]


@pytest.fixture(scope="module", params=CONVERTED)
def converted(request, shared_dir):
    """(doc, qt, raw, minimised, compacted, samples) for one shared file."""
    path = shared_strategy(shared_dir, request.param)
    doc = load_strategy(path)
    qt = QTree.load(path)
    raw = qt.to_decision_tree()
    small = raw.minimized()
    compact = small.compacted()
    x = np.vstack([sample_observations(qt, doc, N_SAMPLES, seed=11), leaf_centres(qt)])
    return doc, qt, raw, small, compact, x


@pytest.fixture(scope="module")
def authored():
    qt = QTree.from_dict(authored_strategy())
    raw = qt.to_decision_tree()
    return qt, raw, raw.minimized(), raw.compacted(), authored_grid()


def assert_same(qt: QTree, tree: DecisionTree, x: np.ndarray) -> None:
    expected, _ = qt.predict(x)
    got, _ = tree.predict(x)
    bad = np.flatnonzero(got != expected)
    assert bad.size == 0, f"{bad.size} of {len(x)} differ, first at {x[bad[0]].tolist()}: {got[bad[0]]} != {expected[bad[0]]}"


def dt_leaf_centres(tree: DecisionTree, qt: QTree) -> np.ndarray:
    _, lo, hi = tree.leaf_boxes()
    centres = box_centres(lo, hi)
    s = len(qt.statevars)
    # integer cells (v-1, v]: take the integer v (or the one past an open upper end)
    centres[:, :s] = np.where(np.isfinite(hi[:, :s]), hi[:, :s], lo[:, :s] + 1)
    return centres[np.isfinite(centres).all(axis=1)]


def test_conversion_exact(converted):
    doc, qt, raw, small, compact, x = converted
    for tree in (raw, small, compact):
        assert_same(qt, tree, x)
        assert_same(qt, tree, dt_leaf_centres(raw, qt))
    assert compact.size <= small.size <= raw.size
    assert small.n_leaves == (small.size + 1) // 2
    # an independent check on a subset: the plain reference evaluator
    sub = x[:: max(1, len(x) // 2000)]
    np.testing.assert_array_equal(compact.predict(sub)[0], [ref_predict(doc, row) for row in sub])


def test_discrete_dims_split_first(converted):
    _, qt, raw, small, _, _ = converted
    s = len(qt.statevars)
    for tree in (raw, small):
        # along every path, all statevar splits come before any pointvar split
        stack = [(0, False)]
        while stack:
            n, seen_point = stack.pop()
            f = int(tree.feature[n])
            if f < 0:
                continue
            assert not (f < s and seen_point)
            stack += [(int(tree.left[n]), seen_point or f >= s), (int(tree.right[n]), seen_point or f >= s)]
    assert raw.integer_dims == s and raw.feature_names == [*qt.statevars, *qt.pointvars]
    assert raw.action_names == qt.actions


def test_bounds_within_qtree(converted):
    _, qt, raw, small, _, _ = converted
    s = len(qt.statevars)
    q_low, q_high = qt.bounds()
    for tree in (raw, small):
        low, high = tree.bounds()
        # pointvar splits come from the Q-trees' bounds; key cells are (v-1, v]
        assert np.all((low[s:] >= q_low[s:]) | np.isinf(low[s:]))
        assert np.all((high[s:] <= q_high[s:]) | np.isinf(high[s:]))
        if s:
            np.testing.assert_array_equal(low[:s], q_low[:s] - 1)
            np.testing.assert_array_equal(high[:s], q_high[:s])


def test_authored_exact(authored):
    qt, raw, small, compact, grid = authored
    doc = authored_strategy()
    expected = [ref_predict(doc, row) for row in grid]
    for tree in (raw, small, compact):
        np.testing.assert_array_equal(tree.predict(grid)[0], expected)
        assert_same(qt, tree, dt_leaf_centres(tree, qt))
    # the tree keeps the -1 cells: no regressor, or nothing allowed
    assert -1 in set(small.action.tolist())
    assert int(small.predict([2, 1, 0.0, 0.0])[0]) == -1
    assert int(small.predict([2.5, 1, 0.0, 0.0])[0]) == -1
    single, state = small.predict(np.array([0, 1, 2.0, 0.0]))
    assert single.shape == () and state is None


def test_minimise_merges_and_drops(authored):
    # a hand-made redundant tree: x0 <= 1 ? (x0 <= 2 ? A : B) : (x1 <= 0 ? A : A)
    tree = DecisionTree([0, 0, -1, -1, 1, -1, -1], [1.0, 2.0, 0, 0, 0.0, 0, 0], [1, 2, -1, -1, 5, -1, -1],
                        [4, 3, -1, -1, 6, -1, -1], [-1, -1, 0, 1, -1, 0, 0], n_features=2)
    small = tree.minimized()
    assert small.size == 1 and small.action.tolist() == [0]
    x = np.random.default_rng(0).uniform(-3, 3, size=(500, 2))
    np.testing.assert_array_equal(tree.predict(x)[0], small.predict(x)[0])


def test_save_load_round_trip(tmp_path, authored):
    _, raw, small, _, grid = authored
    for tree in (raw, small):
        path = tmp_path / "tree.json"
        tree.save(path)
        again = DecisionTree.load(path)
        for name in ("feature", "threshold", "left", "right", "action"):
            np.testing.assert_array_equal(getattr(again, name), getattr(tree, name))
        assert (again.n_features, again.integer_dims) == (tree.n_features, tree.integer_dims)
        assert again.feature_names == tree.feature_names and again.action_names == tree.action_names
        np.testing.assert_array_equal(again.predict(grid)[0], tree.predict(grid)[0])
        assert tree.export("json") == path.read_text()


def test_constructor_rejects_non_trees():
    with pytest.raises(ValueError, match="two parents"):
        DecisionTree([0, -1], [0.0, 0.0], [1, -1], [1, -1], [-1, 0], n_features=1)
    with pytest.raises(ValueError, match="out of range"):
        DecisionTree([3, -1, -1], [0.0, 0, 0], [1, -1, -1], [2, -1, -1], [-1, 0, 0], n_features=1)
    with pytest.raises(ValueError, match="one tree"):
        DecisionTree([-1, 1, -1], [0.0, 0.0, 0.0], [-1, 2, -1], [-1, 1, -1], [0, -1, 0], n_features=2)


# ----------------------------------------------------------------------------- exports
def run_python(source: str, x: np.ndarray, name: str = "predict") -> list[int]:
    namespace: dict = {}
    exec(compile(source, "<export>", "exec"), namespace)  # noqa: S102
    assert not any(k for k in namespace if k not in (name, "__builtins__", "__doc__") and not k.startswith("_"))
    return [namespace[name](row.tolist()) for row in x]


def test_python_export_shared(converted):
    _, qt, _, small, compact, x = converted
    for tree in (compact, small) if small.size < 50_000 else (compact,):
        source = tree.export("python")
        assert "import" not in source
        assert run_python(source, x) == qt.predict(x)[0].tolist()


@pytest.mark.parametrize("style", ["nested", "table"])
def test_python_export_styles(authored, style):
    qt, _, small, _, grid = authored
    source = small.export("python", function_name="choose", style=style)
    assert run_python(source, grid, "choose") == qt.predict(grid)[0].tolist()


GCC = shutil.which("gcc")
needs_gcc = pytest.mark.skipif(GCC is None, reason="gcc not installed")


def compile_and_run(source: str, x: np.ndarray, tmp_path, function: str = "strategy", libm: bool = False,
                    header: str = "") -> list[int]:
    d = x.shape[1]
    main = f"""
#include <stdio.h>
int main(void)
{{
    double obs[{d}];
    for (;;) {{
        for (int j = 0; j < {d}; j++)
            if (scanf("%lf", &obs[j]) != 1) return 0;
        printf("%d\\n", {function}(obs));
    }}
}}
"""
    c_file = tmp_path / "strategy.c"
    c_file.write_text(header + source + main)
    exe = tmp_path / "strategy"
    cmd = [GCC, "-std=c99", "-O1", "-Wall", "-Wextra", "-Werror", str(c_file), "-o", str(exe)] + (["-lm"] if libm else [])
    subprocess.run(cmd, check=True, capture_output=True, timeout=240)
    stdin = "\n".join(" ".join(repr(float(v)) for v in row) for row in x) + "\n"
    out = subprocess.run([str(exe)], input=stdin, capture_output=True, text=True, check=True, timeout=60)
    return [int(v) for v in out.stdout.split()]


@needs_gcc
def test_c_export_shared(converted, tmp_path):
    _, qt, _, _, compact, x = converted
    some = x[np.random.default_rng(5).choice(len(x), 400, replace=False)]
    assert compile_and_run(compact.export("c"), some, tmp_path) == qt.predict(some)[0].tolist()


@needs_gcc
@pytest.mark.parametrize("style", ["nested", "table"])
def test_c_export_styles(authored, tmp_path, style):
    qt, _, small, _, grid = authored
    source = small.export("c", function_name="pick", style=style)
    assert compile_and_run(source, grid, tmp_path, "pick") == qt.predict(grid)[0].tolist()


def _balanced(text: str) -> bool:
    pairs = {")": "(", "]": "[", "}": "{"}
    stack = []
    body = text.split("*/", 1)[1] if text.startswith("/*") else text  # the header comment has names
    for ch in body:
        if ch in "([{":
            stack.append(ch)
        elif ch in pairs:
            if not stack or stack.pop() != pairs[ch]:
                return False
    return not stack


@pytest.mark.parametrize("style", ["nested", "table"])
def test_uppaal_export_plausible(authored, style):
    qt, _, small, _, _ = authored
    text = small.export("uppaal", style=style)
    assert _balanced(text)
    assert "int strategy(double x0, double x1, double x2, double x3)\n{" in text
    assert "floor(x0) != x0" in text and "floor(x1) != x1" in text
    assert "e-" not in text.split("*/", 1)[1] and "e+" not in text.split("*/", 1)[1]
    assert text.count("return") >= (small.n_leaves if style == "nested" else 1)


def test_uppaal_export_shared(converted):
    _, qt, _, _, compact, _ = converted
    text = compact.export("uppaal")
    assert _balanced(text)
    params = ", ".join(f"double x{j}" for j in range(qt.n_features))
    assert f"int strategy({params})" in text


@needs_gcc
def test_uppaal_nested_export_is_c(authored, tmp_path):
    """The nested UPPAAL function is also C: compile it (with math.h's floor) and compare."""
    qt, _, small, _, grid = authored
    d = qt.n_features
    wrapper = "int strategy_obs(const double *obs) { return strategy(" + ", ".join(f"obs[{j}]" for j in range(d)) + "); }\n"
    source = small.export("uppaal", style="nested") + wrapper
    got = compile_and_run(source, grid[np.isfinite(grid).all(axis=1)], tmp_path, "strategy_obs", libm=True,
                          header="#include <math.h>\n")
    assert got == qt.predict(grid[np.isfinite(grid).all(axis=1)])[0].tolist()


def test_dot_export(authored, tmp_path):
    _, _, small, _, _ = authored
    text = small.export("dot", tmp_path / "tree.dot")
    assert text.startswith('digraph "strategy" {') and text.rstrip().endswith("}")
    assert text.count("shape=box") == small.n_leaves and text.count("shape=ellipse") == small.size - small.n_leaves
    assert text.count(" -> n") == 2 * (small.size - small.n_leaves)
    assert (tmp_path / "tree.dot").read_text() == text
    assert '"P.mode <= ' in text and 'label="0: P.A->P.B { a }"' in text and 'label="-1: none"' in text


@pytest.mark.skipif(shutil.which("dot") is None, reason="graphviz 'dot' not installed")
def test_png_export(authored, tmp_path):
    _, _, small, _, _ = authored
    out = small.export("png", tmp_path / "tree.png")
    assert (tmp_path / "tree.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out == str(tmp_path / "tree.png")


def test_png_without_dot(authored, tmp_path, monkeypatch):
    _, _, small, _, _ = authored
    monkeypatch.setattr(export_module.shutil, "which", lambda name: None)
    with pytest.raises(RuntimeError, match="graphviz"):
        small.export("png", tmp_path / "tree.png")


def test_export_errors(authored):
    _, _, small, _, _ = authored
    with pytest.raises(ValueError, match="unknown export format"):
        small.export("svg")
    with pytest.raises(ValueError, match="style"):
        small.export("c", style="fancy")
    with pytest.raises(ValueError, match="needs a path"):
        small.export("png")


def test_to_decision_tree_minimized_flag(authored):
    qt, _, small, _, _ = authored
    again = qt.to_decision_tree(minimized=True)
    assert again.size == small.size
    assert math.isfinite(again.threshold.sum())


# ----------------------------------------------------------------------------- random strategies
def random_tree(rng, n_point: int, depth: int, grid: list[float]):
    if depth == 0 or rng.random() < 0.25:
        r = rng.random()
        if r < 0.08:
            return "inf"
        if r < 0.12:
            return "-inf"
        return int(rng.integers(0, 4)) if r < 0.8 else float(rng.integers(0, 4)) / 2
    return {"var": int(rng.integers(0, n_point)), "bound": float(rng.choice(grid)),
            "low": random_tree(rng, n_point, depth - 1, grid), "high": random_tree(rng, n_point, depth - 1, grid)}


def random_strategy(seed: int) -> dict:
    """Small integer Q-values (many ties), inf leaves, missing actions, mixed minimize, shared bounds."""
    rng = np.random.default_rng(seed)
    n_state = int(rng.integers(0, 3))
    n_point = int(rng.integers(1, 4))
    n_actions = int(rng.integers(1, 5))
    grid = [-1.0, 0.0, 0.5, 1.0, 2.5]
    keys = {tuple(int(v) for v in rng.integers(-1, 3, size=n_state)) for _ in range(int(rng.integers(1, 5)))}
    if n_state == 0:
        keys = {(1,)}
    regressors = {}
    for key in sorted(keys):
        allowed = [a for a in range(n_actions) if rng.random() < 0.8]
        regressors["(" + ",".join(map(str, key)) + ")"] = {
            "type": "act->point->val", "representation": "simpletree", "minimize": int(rng.integers(0, 2)),
            "regressor": {str(a): random_tree(rng, n_point, int(rng.integers(0, 5)), grid) for a in allowed}}
    return {"version": 1.0, "type": "state->regressor", "representation": "map",
            "actions": {str(a): f"a{a}" for a in range(n_actions)},
            "statevars": [f"s{j}" for j in range(n_state)], "pointvars": [f"p{j}" for j in range(n_point)],
            "locationnames": {}, "regressors": regressors}


def random_points(doc: dict, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    values = [-1.0, 0.0, 0.5, 1.0, 2.5]
    values += [float(np.nextafter(v, np.inf)) for v in values] + [-3.0, 0.25, 0.75, 1.75, 4.0]
    values += [math.nan, math.inf, -math.inf]  # NaN is no state (action -1); inf is ordered
    n = 600
    points = rng.choice(values, size=(n, len(doc["pointvars"])))
    if not doc["statevars"]:
        return points
    disc = rng.choice([-2.0, -1.0, 0.0, 1.0, 2.0, 3.0, 0.5, math.nan, math.inf], size=(n, len(doc["statevars"])))
    return np.hstack([disc, points])


@pytest.mark.parametrize("seed", range(40))
def test_random_strategies_exact(seed):
    doc = random_strategy(seed)
    qt = QTree.from_dict(doc)
    x = random_points(doc, seed)
    expected = [ref_predict(doc, row) for row in x]
    np.testing.assert_array_equal(qt.predict(x)[0], expected)
    raw = qt.to_decision_tree()
    for tree in (raw, raw.minimized(), raw.compacted()):
        np.testing.assert_array_equal(tree.predict(x)[0], expected)
        assert_same(qt, tree, dt_leaf_centres(raw, qt))
    if len(leaf_centres(qt)):
        assert_same(qt, raw.minimized(), leaf_centres(qt))
    assert run_python(raw.minimized().export("python"), x) == expected
