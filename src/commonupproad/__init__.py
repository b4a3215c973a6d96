"""commonupproad: formally verified motion planning on CommonRoad scenarios.

The pipeline is the package layout: ``scenario`` -> ``dynamics``/``geometry``
-> ``game`` -> ``engine`` -> ``strategy`` -> ``commonroad``. The names most
programs need are available here::

    import commonupproad as cu

    task = cu.load_task("scenario.xml")              # a CommonRoad file -> PlanningTask
    game = cu.TimedGame.from_task(task, "unicycle", horizon=6)
    graph = cu.explore(game)                          # the layered game graph
    safe = cu.solve(graph, "A[] safe")                # verdict + permissive strategy
    model = cu.Model(game)                            # UPPAAL queries on the engine
    report = cu.plan("scenario.xml", "out")           # ``commonupproad plan``'s phases and files
    cu.export_uppaal(game, "model.xml", "model.q")    # the game as a UPPAAL 5 model

``cu.plan`` uses its options as given (default: the ``default`` preset in sampled time, ``Limits()``,
``RecedingOptions()``); the command line's continuous time, 5 M states and 300 s come from
:func:`commonupproad.planning.plan_options`, ``PLAN_STATE_BUDGET`` and ``PLAN_TIME_LIMIT``.

Everything but the errors is imported on first use, so ``import commonupproad``
stays fast. Every error the package raises derives from :class:`Error`.
"""
from __future__ import annotations

import sys as _sys

if _sys.argv and _sys.argv[0].rsplit("/", 1)[-1] == "commonupproad":  # the console script: from this first
    import _signal  # line on, Ctrl-C and SIGTERM end start-up with one line and exit 3 (no imports needed)
    import os as _os

    def _startup_exit(signum, frame):  # replaced by commonupproad._signals once the command runs
        _os.write(2, b"interrupted: inconclusive\n")
        _os._exit(3)

    _signal.signal(_signal.SIGINT, _startup_exit)
    _signal.signal(_signal.SIGTERM, _startup_exit)

import importlib

from .errors import Error, InputError


def _version() -> str:
    """The installed package's version (importlib.metadata is imported only when it is asked for)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("commonupproad")
    except PackageNotFoundError:  # running from a source tree without installation
        return "0.0.0"

#: public name -> the module that defines it (imported on first access)
_LAZY = {
    # scenario
    "load_task": "commonupproad.scenario.loader",
    "read_scenario": "commonupproad.scenario.loader",
    "PlanningTask": "commonupproad.scenario.task",
    "DEMOS": "commonupproad.scenario.demos",
    # game
    "TimedGame": "commonupproad.game.timed_game",
    "GameOptions": "commonupproad.game.options",
    "preset": "commonupproad.game.options",
    # engine
    "Limits": "commonupproad.engine.explore",
    "explore": "commonupproad.engine.explore",
    "solve": "commonupproad.engine.fixpoint",
    "optimize": "commonupproad.engine.dp",
    "simulate": "commonupproad.engine.simulate",
    "learn": "commonupproad.engine.learn",
    "LearningOptions": "commonupproad.engine.learn",
    "verified_learning": "commonupproad.engine.verified_learning",
    "RecedingOptions": "commonupproad.engine.receding",
    "plan_receding": "commonupproad.engine.receding",
    "Verdict": "commonupproad.engine.verdict",
    "PlanResult": "commonupproad.engine.planner",
    "SingleHorizonPlanner": "commonupproad.engine.planner",
    "RecedingPlanner": "commonupproad.engine.planner",
    "make_planner": "commonupproad.engine.planner",
    # queries
    "Model": "commonupproad.query.model",
    # strategies
    "QTree": "commonupproad.strategy.qtree",
    "DecisionTree": "commonupproad.strategy.decision_tree",
    "PermissiveTree": "commonupproad.strategy.permissive",
    # the plan job
    "plan": "commonupproad.planning",
    "run_plan": "commonupproad.planning",
    "PlanReport": "commonupproad.planning",
    # gymnasium
    "PlanningEnv": "commonupproad.gym.env",
    # UPPAAL
    "export_uppaal": "commonupproad.uppaal.export",
    "check_model": "commonupproad.uppaal.lang",
}
#: public names whose attribute in the defining module is spelt differently
_RENAMED = {"plan": "run_plan"}

__all__ = ["Error", "InputError", "__version__", *sorted(_LAZY)]


def __getattr__(name: str):
    if name == "__version__":
        globals()["__version__"] = value = _version()
        return value
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'commonupproad' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), _RENAMED.get(name, name))
    globals()[name] = value  # later look-ups skip __getattr__
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY) | {"__version__"})
