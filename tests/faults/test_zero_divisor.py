"""A divisor that is 0 only in some states: one clear error naming the expression (exit 2), never a silent
inf, NaN or 0; where C would not evaluate the quotient (``&&``, ``||``, ``imply``, ``?:``) it is no error."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from commonupproad.engine.explore import explore
from commonupproad.query.errors import EvaluationError
from commonupproad.query.expressions import compile_expression
from commonupproad.query import parse_query

TESTS = Path(__file__).resolve().parents[1]
for _d in (TESTS, TESTS / "uppaal"):
    if str(_d) not in sys.path:
        sys.path.insert(0, str(_d))


@pytest.fixture(scope="module")
def game(demo_dir):
    from commonupproad.game import GameModel
    from commonupproad.scenario import load_task

    return GameModel.from_task(load_task(demo_dir["overtake"]), "paper", horizon=3)


@pytest.fixture(scope="module")
def layers(game):
    return explore(game).layers


def expr(text: str, game):
    return compile_expression(parse_query(f"E<> {text}").formula.body, game)


@pytest.mark.parametrize("text, t", [("10 / (t - 1) > 0", 1), ("10 % (t - 2) >= 0", 2),
                                     ("1.5 / (t - 1) > 0", 1), ("(t == 3 ? 0 : 7 / (t - 3)) + 4 / (t - 1) > 0", 1),
                                     ("x / (t * 0) > 1", 0)])
def test_a_zero_divisor_in_some_states_is_an_error_naming_it(game, layers, text, t):
    e = expr(text, game)
    with pytest.raises(EvaluationError) as err:
        e.layer_masks(layers)
    msg = str(err.value)
    assert "\n" not in msg and "by zero in" in msg and f"t={t}" in msg
    quotient = text.split(" > ")[0].split(" >= ")[0]
    assert any(part.strip("() ") in msg for part in quotient.split(" + ")), msg


@pytest.mark.parametrize("text, by_t", [
    ("t != 1 && 10 / (t - 1) > 0", lambda t: t != 1 and 10 // (t - 1) > 0),
    ("t == 1 || 10 % (t - 1) >= 0", lambda t: t == 1 or 10 % (t - 1) >= 0),
    ("t != 1 imply 10 / (t - 1) > 0", lambda t: t == 1 or 10 // (t - 1) > 0),
    ("(t == 1 ? 0 : 10 / (t - 1)) >= 3", lambda t: (0 if t == 1 else int(10 / (t - 1))) >= 3),
    ("!(t == 1) && (t == 2 ? 1 : 6 / (t - 1)) > 2", lambda t: t != 1 and (1 if t == 2 else int(6 / (t - 1))) > 2)])
def test_quotients_that_c_would_not_evaluate_are_no_error(game, layers, text, by_t):
    masks = expr(text, game).layer_masks(layers)
    for t, (layer, m) in enumerate(zip(layers, masks)):  # the value depends on t only
        assert m.shape == (len(layer),) and bool(np.all(m == by_t(t))), (t, m)


def test_the_cli_gives_one_line_and_exit_2(tmp_path):
    from test_cli import run_cli

    r = run_cli("query", "--demo-name", "overtake", "--horizon", "3", "E<> 10 / (t - 2) > 1", cwd=tmp_path)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "division by zero in '10 / (t - 2)'" in lines[0] and "t=2" in lines[0]
    r = run_cli("query", "--demo-name", "overtake", "--horizon", "3", "E<> t != 2 && 10 / (t - 2) > 1", cwd=tmp_path)
    assert r.returncode == 0, r.stderr


def test_simulate_zero_divisor_is_an_error(game):
    from commonupproad.query import Model

    with pytest.raises(EvaluationError, match=r"division by zero in '6 / t'"):
        Model(game).query("simulate [<=3; 4] { 6 / t }")
    values = Model(game).query("simulate [<=3; 4] { t > 0 ? 6 / t : -1 }").trace["values"]
    assert np.all(values[0, :, 0] == -1)


def _counter(n: int = 6) -> str:
    from model_text import nta, template

    edge = ('<transition id="e1" controllable="true"><source ref="id0"/><target ref="id0"/>'
            f'<label kind="guard">n &lt; {n}</label><label kind="assignment">n++</label></transition>')
    return nta(f"int[0,{n}] n; double d = 0.0;",
               template("P", locs='<location id="id0"><name>A</name></location>', trans=edge), "system P;")


@pytest.mark.parametrize("query, quotient", [("E<> 12 / (n - 3) == 4", "12 / (n - 3)"),
                                             ("A[] 12 % (3 - n) >= 0", "12 % (3 - n)"),
                                             ("E<> 1.0 / (n - 2) > 100.0", "1.0 / (n - 2)"),
                                             ("control: A[] 6 / (n - 5) > -100", "6 / (n - 5)")])
def test_uppaal_verify_names_the_expression(tmp_path, query, quotient):
    from test_cli import run_cli

    model = tmp_path / "counter.xml"
    model.write_text(_counter())
    r = run_cli("uppaal", "verify", model, "-q", query, cwd=tmp_path)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, (r.returncode, r.stdout, r.stderr)
    assert "by zero in" in lines[0] and "-q 1" in lines[0] and repr(quotient) in lines[0], (lines, quotient)


def test_uppaal_guarded_quotients_are_no_error(tmp_path):
    from commonupproad.uppaal.verify.verifier import run_command

    model = tmp_path / "counter.xml"
    model.write_text(_counter())
    code, out, err = run_command(model, None, ("E<> n != 3 && 12 / (n - 3) == 4", "A[] n == 3 || 12 % (n - 3) >= -12",
                                               "E<> (n == 2 ? 0.0 : 1.0 / (n - 2)) > 0.9"), False, None, None)
    assert code == 0 and not err, (out, err)
    assert out.count("is satisfied") == 3
