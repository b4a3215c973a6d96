"""CommonRoad XML -> PlanningTask (road, obstacles, ego, goal), and demo scenarios."""
from .loader import ScenarioError, load_task, read_scenario, vehicle_parameters
from .summary import ScenarioSummary, summarize
from .task import (
    AngleInterval,
    DynamicObstacle,
    Ego,
    Goal,
    GoalState,
    Interval,
    Lanelet,
    Occupancy,
    PlanningTask,
    Road,
    StaticObstacle,
    VehicleParameters,
    VehicleState,
)

__all__ = [
    "AngleInterval", "DynamicObstacle", "Ego", "Goal", "GoalState", "Interval", "Lanelet",
    "Occupancy", "PlanningTask", "Road", "ScenarioError", "ScenarioSummary", "StaticObstacle",
    "VehicleParameters", "VehicleState", "load_task", "read_scenario", "summarize", "vehicle_parameters",
]
