"""A printable summary of a scenario file (what ``commonupproad info`` shows)."""
from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

from .loader import convert_goal, convert_initial_state, read_scenario
from .shapes import shape_kind


@dataclass(frozen=True)
class GoalSummary:
    time_steps: tuple[int, int]
    position: str | None
    goal_lanelets: tuple[int, ...] | None
    velocity: tuple[float, float] | None
    orientation: tuple[float, float] | None


@dataclass(frozen=True)
class ProblemSummary:
    id: int
    initial_time_step: int
    position: tuple[float, float]
    orientation: float
    velocity: float
    goals: tuple[GoalSummary, ...]


@dataclass(frozen=True)
class ScenarioSummary:
    scenario_id: str
    path: str
    dt: float
    lanelets: int
    static_obstacles: int
    dynamic_obstacles: int
    traffic_lights: int
    prediction_time_steps: tuple[int, int]
    planning_problems: tuple[ProblemSummary, ...]

    def to_dict(self) -> dict:
        return asdict(self)

    def to_text(self) -> str:
        lines = [
            f"scenario        {self.scenario_id}  ({self.path})",
            f"dt              {self.dt} s",
            f"lanelets        {self.lanelets}",
            f"obstacles       {self.static_obstacles} static, {self.dynamic_obstacles} dynamic",
            f"traffic lights  {self.traffic_lights}",
            f"predictions     time steps {self.prediction_time_steps[0]}..{self.prediction_time_steps[1]}"
            f" ({(self.prediction_time_steps[1] - self.prediction_time_steps[0]) * self.dt:.1f} s)",
            f"planning problems {len(self.planning_problems)}",
        ]
        for p in self.planning_problems:
            lines.append(
                f"  #{p.id}: start ({p.position[0]:.2f}, {p.position[1]:.2f}) at t={p.initial_time_step},"
                f" heading {p.orientation:.3f} rad, speed {p.velocity:.2f} m/s"
            )
            for g in p.goals:
                parts = [f"time steps {g.time_steps[0]}..{g.time_steps[1]}"]
                if g.position:
                    parts.append(f"position {g.position}")
                if g.goal_lanelets:
                    parts.append("lanelets " + ",".join(str(i) for i in g.goal_lanelets))
                if g.velocity:
                    parts.append(f"velocity {g.velocity[0]:.2f}..{g.velocity[1]:.2f} m/s")
                if g.orientation:
                    parts.append(f"orientation {g.orientation[0]:.3f}..{g.orientation[1]:.3f} rad")
                lines.append("      goal: " + "; ".join(parts))
        return "\n".join(lines)


def summarize(path: str | Path) -> ScenarioSummary:
    scenario, problems = read_scenario(path)
    steps = [int(o.initial_state.time_step) for o in scenario.dynamic_obstacles]
    for o in scenario.dynamic_obstacles:
        if o.prediction is not None:
            steps.append(int(o.prediction.final_time_step))
    pps = []
    for pp in problems.planning_problem_dict.values():
        s = convert_initial_state(pp)
        goals = []
        for g in convert_goal(pp).states:
            goals.append(
                GoalSummary(
                    time_steps=(int(g.time_step.start), int(g.time_step.end)),
                    position=shape_kind(g.position) if g.position is not None else None,
                    goal_lanelets=g.goal_lanelets,
                    velocity=(g.velocity.start, g.velocity.end) if g.velocity else None,
                    orientation=(g.orientation.start, g.orientation.end) if g.orientation else None,
                )
            )
        pps.append(
            ProblemSummary(int(pp.planning_problem_id), s.time_step, s.position, s.orientation, s.velocity, tuple(goals))
        )
    return ScenarioSummary(
        scenario_id=str(scenario.scenario_id),
        path=str(path),
        dt=float(scenario.dt),
        lanelets=len(scenario.lanelet_network.lanelets),
        static_obstacles=len(scenario.static_obstacles),
        dynamic_obstacles=len(scenario.dynamic_obstacles),
        traffic_lights=len(scenario.lanelet_network.traffic_lights),
        prediction_time_steps=(min(steps, default=0), max(steps, default=0)),
        planning_problems=tuple(pps),
    )
