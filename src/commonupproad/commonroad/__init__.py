"""Back to CommonRoad: trajectories, scenario and solution files, animations."""
from .trajectory import EgoTrajectory, plan_to_trajectory

__all__ = ["EgoTrajectory", "plan_to_trajectory"]
