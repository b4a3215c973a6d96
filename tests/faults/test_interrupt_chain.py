"""An interrupt that a C extension reports as its own error (CPython's SystemError "returned a result with
an exception set", whose cause is the KeyboardInterrupt) still ends a run as an interrupt."""
from __future__ import annotations

import contextlib
import importlib
import io

import pytest

from commonupproad._signals import is_interrupt


def _reported_by_c_extension() -> SystemError:
    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as cause:
            raise SystemError("CPUDispatcher(<function f>) returned a result with an exception set") from cause
    except SystemError as exc:
        return exc


def test_is_interrupt_follows_the_cause_chain():
    assert is_interrupt(KeyboardInterrupt())
    assert is_interrupt(_reported_by_c_extension())
    assert not is_interrupt(SystemError("a real SystemError"))
    assert not is_interrupt(ValueError("x"))
    looped = ValueError("loop")
    looped.__context__ = looped
    assert not is_interrupt(looped)


def test_explore_stops_with_its_statistics(monkeypatch, demo_dir):
    explore_module = importlib.import_module("commonupproad.engine.explore")
    from commonupproad.game.timed_game import TimedGame
    from commonupproad.scenario import load_task

    game = TimedGame.from_task(load_task(demo_dir["overtake"]), "unicycle", horizon=4)
    calls = {"n": 0}
    real = explore_module._expand_layer

    def expand(*args):
        calls["n"] += 1
        if calls["n"] == 2:
            raise _reported_by_c_extension()
        return real(*args)

    monkeypatch.setattr(explore_module, "_expand_layer", expand)
    graph = explore_module.explore(game)
    assert graph.stats.stopped_by == "interrupt" and not graph.complete
    assert graph.stats.states > 1


def test_a_real_system_error_is_not_taken_for_an_interrupt(monkeypatch, demo_dir):
    explore_module = importlib.import_module("commonupproad.engine.explore")
    from commonupproad.game.timed_game import TimedGame
    from commonupproad.scenario import load_task

    game = TimedGame.from_task(load_task(demo_dir["overtake"]), "unicycle", horizon=4)

    def expand(*args):
        raise SystemError("a bug")

    monkeypatch.setattr(explore_module, "_expand_layer", expand)
    with pytest.raises(SystemError):
        explore_module.explore(game)


def test_command_line_exits_3(monkeypatch):
    from commonupproad import cli

    def reported(*args, **kwargs):
        raise _reported_by_c_extension()

    monkeypatch.setattr(cli.cli, "invoke", reported)
    err = io.StringIO()
    with contextlib.redirect_stderr(err), pytest.raises(SystemExit) as exit_info:
        cli.main(["plan", "--demo"])
    assert exit_info.value.code == 3
    assert err.getvalue() == "interrupted: inconclusive\n"  # one line, no empty one before it


def test_an_interrupted_demo_leaves_the_folder_as_it_was(monkeypatch, tmp_path):
    """``plan --demo`` writes the demo's scenario before planning; interrupted, the run removes it again (and the
    folder, when the run made it): the folder is as it was."""
    from commonupproad import cli, planning

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(planning, "run_plan", interrupted)
    fresh = tmp_path / "fresh"
    kept = tmp_path / "kept"
    kept.mkdir()
    (kept / "notes.txt").write_text("mine")
    for out in (fresh, kept):
        with contextlib.redirect_stderr(io.StringIO()), pytest.raises(SystemExit) as exit_info:
            cli.main(["plan", "--demo", "--out", str(out), "--no-validate"])
        assert exit_info.value.code == 3
    assert not fresh.exists()
    assert sorted(p.name for p in kept.iterdir()) == ["notes.txt"] and (kept / "notes.txt").read_text() == "mine"
