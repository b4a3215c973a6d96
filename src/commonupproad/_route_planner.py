"""commonroad-route-planner's two planners, without loading its picture module until a picture is drawn.

``commonroad_route_planner.reference_path_planner`` imports ``utility.visualization`` at its top for one
function, ``debug_visualize``, which it calls only on a fallback path (no candidate path is well oriented).
That module imports matplotlib.pyplot and commonroad-io's renderer (about 1 CPU-s, most of the route phase on
a plan that draws nothing, e.g. one without a safe plan).  :func:`planners` puts a stand-in module in its place
whose ``debug_visualize`` imports the real module on its first call and calls it: the route planner behaves
exactly as before, the import is paid only when that fallback runs.  If the module is already loaded (or
another stand-in is), nothing is replaced.
"""
from __future__ import annotations

import importlib
import sys
import types

VISUALIZATION = "commonroad_route_planner.utility.visualization"


def _real_visualization() -> types.ModuleType:
    """The route planner's real picture module (imported now if only the stand-in is loaded)."""
    module = sys.modules.get(VISUALIZATION)
    if module is None or getattr(module, "__stand_in__", False):
        sys.modules.pop(VISUALIZATION, None)
        module = importlib.import_module(VISUALIZATION)
    return module


class _StandIn(types.ModuleType):
    """``utility.visualization`` until first used: any attribute but ``debug_visualize`` loads the real one."""

    __stand_in__ = True

    def __getattr__(self, name: str):
        if name.startswith("__"):
            raise AttributeError(name)
        return getattr(_real_visualization(), name)


def _debug_visualize(*args, **kwargs):
    return _real_visualization().debug_visualize(*args, **kwargs)


def _install_stand_in() -> None:
    if VISUALIZATION in sys.modules:
        return
    import commonroad_route_planner.utility  # noqa: F401  (the package, so the stand-in's parent exists)

    stand_in = _StandIn(VISUALIZATION, _real_visualization.__doc__)
    stand_in.debug_visualize = _debug_visualize
    sys.modules[VISUALIZATION] = stand_in


def planners():
    """``(RoutePlanner, ReferencePathPlanner)`` of commonroad-route-planner, commonroad-clcs loaded fork-safe
    first (:mod:`._clcs`).  Raises ImportError when the route planner is not installed."""
    from . import _clcs

    _clcs.load()
    _install_stand_in()
    from commonroad_route_planner.reference_path_planner import ReferencePathPlanner
    from commonroad_route_planner.route_planner import RoutePlanner

    return RoutePlanner, ReferencePathPlanner
