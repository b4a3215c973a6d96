"""Engines over the game: exhaustive exploration, fixpoints, DP, synthesis planning; the DFS slice."""
from .dp import OptimalStrategy, optimize
from .explore import EngineStats, GameGraph, Limits, explore
from .fixpoint import PermissiveStrategy, SynthesisResult, solve
from .search import DepthFirstPlanner, SearchLimits, SearchResult, plan_safe
from .synthesis_planner import SynthesisPlan, synthesize

__all__ = ["DepthFirstPlanner", "EngineStats", "GameGraph", "Limits", "OptimalStrategy", "PermissiveStrategy",
           "SearchLimits", "SearchResult", "SynthesisPlan", "SynthesisResult", "explore", "optimize", "plan_safe",
           "solve", "synthesize"]
