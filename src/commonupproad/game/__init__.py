"""The sampled-time game: fixed-point state, actions, period, horizon, predicates."""
from .config import Action, GameConfig
from .model import Expansion, GameModel

__all__ = ["Action", "Expansion", "GameConfig", "GameModel"]
