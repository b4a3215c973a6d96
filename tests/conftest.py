"""Shared fixtures: the shared scenario corpus (../shared, optional) and the demo scenarios."""
from __future__ import annotations

from pathlib import Path

import pytest

#: The shared corpus lives next to the repository (``../shared``); it may be absent.
SHARED = Path(__file__).resolve().parents[1].parent / "shared"
SHARED_REASON = f"shared scenario corpus not found at {SHARED}"


def shared_scenarios() -> list[Path]:
    """All shared CommonRoad files (paper and dev sets), sorted; empty if ../shared is absent."""
    files: list[Path] = []
    for sub in ("paper", "dev"):
        d = SHARED / "scenarios" / sub
        if d.is_dir():
            files.extend(d.glob("*.xml"))
    return sorted(files)


def pytest_generate_tests(metafunc: pytest.Metafunc) -> None:
    """Parametrize any test taking ``shared_scenario`` over the shared files (ids = file names).

    Without ../shared the test gets one skipped parameter instead of silently vanishing.
    """
    if "shared_scenario" not in metafunc.fixturenames:
        return
    files = shared_scenarios()
    if files:
        metafunc.parametrize("shared_scenario", files, ids=[f.name for f in files])
    else:
        metafunc.parametrize(
            "shared_scenario", [pytest.param(None, marks=pytest.mark.skip(reason=SHARED_REASON))], ids=["no-shared"]
        )


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    """The shared corpus directory; skips the test when it is absent."""
    if not SHARED.exists():
        pytest.skip(SHARED_REASON)
    return SHARED


@pytest.fixture(scope="session")
def demo_dir(tmp_path_factory) -> dict[str, Path]:
    """Every demo scenario written as CommonRoad XML once per test run: name -> path."""
    from commonupproad.scenario.demos import DEMOS

    directory = tmp_path_factory.mktemp("demos")
    return {name: demo.write(directory) for name, demo in DEMOS.items()}


@pytest.fixture(scope="session")
def demo_synthesis(demo_dir):
    """``get(name) -> (task, game, plan)``: a demo's game under the demo's own options, synthesised once per test
    run and shared by the tests that only read it (the plan, its strategy, its run)."""
    cache: dict = {}

    def get(name: str):
        if name not in cache:
            from commonupproad.engine import Limits, synthesize
            from commonupproad.game import TimedGame
            from commonupproad.scenario import load_task
            from commonupproad.scenario.demos import DEMOS

            task = load_task(demo_dir[name])
            game = TimedGame(task, DEMOS[name].options())
            cache[name] = (task, game, synthesize(game, Limits(max_states=2_000_000)))
        return cache[name]

    return get
