"""A gymnasium environment for a PlanningTask (see the strategies issue)."""
