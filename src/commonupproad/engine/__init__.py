"""Search and synthesis engines over the game (thin slice: exhaustive depth-first planning)."""
from .search import DepthFirstPlanner, SearchLimits, SearchResult, plan_safe

__all__ = ["DepthFirstPlanner", "SearchLimits", "SearchResult", "plan_safe"]
