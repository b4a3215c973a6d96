"""Geometry: vehicle corners (numba), offroad and collision predicates."""
from .checks import SafetyChecker
from .corners import vehicle_corners

__all__ = ["SafetyChecker", "vehicle_corners"]
