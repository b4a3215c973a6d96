"""The timed game: fixed-point state layout, actions, period, horizon, opponents, predicates.

``GameModel`` (= ``TimedGame``) is what the engines solve; ``DFSModel`` is the
single-state view used by the depth-first engine.
"""
from .config import Action, GameConfig
from .model import DFSModel, Expansion
from .options import PRESETS, GameOptions, preset
from .timed_game import TimedGame

#: the game model the engines solve: ``GameModel.from_task(task, "default", **options)``
GameModel = TimedGame

__all__ = ["Action", "DFSModel", "Expansion", "GameConfig", "GameModel", "GameOptions", "PRESETS", "TimedGame",
           "preset"]
