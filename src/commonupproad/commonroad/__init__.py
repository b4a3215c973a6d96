"""Back to CommonRoad: trajectories, scenario and solution files, animations.

The names below are imported on first use, so a submodule (e.g. ``validation``, whose checker process
the command line forks when it starts) is imported without commonroad-io."""
from __future__ import annotations

import importlib

__all__ = ["EgoTrajectory", "make_trajectory", "run_to_trajectory"]


def __getattr__(name: str):
    if name in __all__:
        value = getattr(importlib.import_module(".trajectory", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
