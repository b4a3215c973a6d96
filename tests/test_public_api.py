"""The curated names at the package root, the error hierarchy and the gymnasium registration."""
import importlib
import inspect
import pkgutil

import pytest

import commonupproad
from commonupproad.errors import Error, InputError


def test_every_exported_name_resolves():
    for name in commonupproad.__all__:
        assert getattr(commonupproad, name) is not None, name
    assert commonupproad.plan is commonupproad.run_plan
    assert set(commonupproad.__all__) <= set(dir(commonupproad))
    with pytest.raises(AttributeError):
        commonupproad.no_such_name  # noqa: B018


def test_documented_names_are_there():
    for name in ("load_task", "plan", "TimedGame", "Model", "QTree", "DecisionTree", "PlanningEnv",
                 "export_uppaal", "Error", "InputError"):
        assert name in commonupproad.__all__


def _modules():
    for info in pkgutil.walk_packages(commonupproad.__path__, "commonupproad."):
        yield importlib.import_module(info.name)


def test_every_exception_class_of_the_package_derives_from_error():
    assert issubclass(InputError, Error) and issubclass(InputError, ValueError)
    seen = []
    for module in _modules():
        for _, cls in inspect.getmembers(module, inspect.isclass):
            if cls.__module__ != module.__name__ or not issubclass(cls, BaseException):
                continue
            if cls.__name__.startswith("_"):  # private control flow, never leaves its module
                continue
            if issubclass(cls, KeyboardInterrupt):  # an interrupt, not an error: `except Exception` must not catch it
                continue
            seen.append(cls)
            assert issubclass(cls, Error), f"{module.__name__}.{cls.__name__} does not derive from Error"
    assert len(seen) >= 10


def test_no_builtin_exception_is_raised_directly():
    """Every ``raise`` of the package names one of its own errors (abstract methods aside)."""
    import ast
    from pathlib import Path

    builtin = {"ValueError", "TypeError", "KeyError", "RuntimeError", "Exception", "IndexError", "OSError"}
    offenders = []
    for path in Path(commonupproad.__file__).parent.rglob("*.py"):
        tree = ast.parse(path.read_text())
        jit = {n for f in ast.walk(tree) if isinstance(f, ast.FunctionDef)
               and any("jit" in ast.unparse(d) for d in f.decorator_list) for n in ast.walk(f)}
        for node in ast.walk(tree):
            if isinstance(node, ast.Raise) and node.exc is not None and node not in jit:
                exc = node.exc.func if isinstance(node.exc, ast.Call) else node.exc
                if isinstance(exc, ast.Name) and exc.id in builtin:
                    offenders.append(f"{path.name}:{node.lineno} {exc.id}")
    assert not offenders, offenders


def test_gymnasium_registration(tmp_path):
    gymnasium = pytest.importorskip("gymnasium")
    from commonupproad.gym import ENV_ID, PlanningEnv
    from commonupproad.scenario.demos import DEMOS

    assert ENV_ID in gymnasium.registry
    path = DEMOS["overtake"].write(tmp_path)
    env = gymnasium.make(f"commonupproad.gym:{ENV_ID}", scenario=str(path), preset="unicycle",
                         game_options={"horizon": 3, "period_steps": 8})
    assert isinstance(env.unwrapped, PlanningEnv)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    with pytest.raises(Error):
        gymnasium.make(ENV_ID)  # neither game nor scenario
