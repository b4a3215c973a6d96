"""GIF animation of a scenario with the planned ego, from MPRenderer frames (imageio, no ffmpeg)."""
from __future__ import annotations

import copy
from pathlib import Path
from typing import Optional, Sequence

import matplotlib

matplotlib.use("Agg", force=False)
import imageio.v3 as iio  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from commonroad.planning.planning_problem import PlanningProblemSet  # noqa: E402
from commonroad.scenario.scenario import Scenario  # noqa: E402
from commonroad.visualization.mp_renderer import MPRenderer  # noqa: E402

EGO_COLOR = "#7b2cbf"


def _plot_limits(scenario: Scenario, xy: np.ndarray, margin: float = 15.0) -> list[float]:
    lo = xy.min(axis=0) - margin
    hi = xy.max(axis=0) + margin
    return [float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])]


def render_frames(
    scenario: Scenario,
    problems: Optional[PlanningProblemSet],
    time_steps: Sequence[int],
    ego_id: Optional[int] = None,
    ego_path: Optional[np.ndarray] = None,
    figsize: tuple[float, float] = (8.0, 5.0),
    dpi: int = 80,
) -> list[np.ndarray]:
    """One RGB frame per time step."""
    limits = _plot_limits(scenario, ego_path[:, :2]) if ego_path is not None and len(ego_path) else None
    if limits is not None:  # fit the figure to the plotted region
        aspect = (limits[3] - limits[2]) / max(limits[1] - limits[0], 1e-6)
        figsize = (figsize[0], float(np.clip(figsize[0] * aspect + 0.4, 2.5, 8.0)))
    fig, ax = plt.subplots(figsize=figsize, dpi=dpi)
    fig.subplots_adjust(left=0.01, right=0.99, bottom=0.01, top=0.93)
    frames = []
    rnd = MPRenderer(ax=ax, plot_limits=limits)
    rnd.draw_params.axis_visible = False
    rnd.draw_params.dynamic_obstacle.draw_icon = False
    rnd.draw_params.dynamic_obstacle.show_label = False
    ego = scenario.obstacle_by_id(ego_id) if ego_id is not None else None
    ego_params = copy.deepcopy(rnd.draw_params.dynamic_obstacle)
    shape_params = ego_params.vehicle_shape.occupancy.shape
    shape_params.facecolor = shape_params.edgecolor = EGO_COLOR
    shape_params.zorder = 60
    try:
        for i, ts in enumerate(time_steps):
            rnd.draw_params.time_begin = int(ts)
            ego_params.time_begin = int(ts)
            if i == 0:  # the road is drawn once and kept
                scenario.lanelet_network.draw(rnd)
            if problems is not None:
                problems.draw(rnd)
            for obs in scenario.obstacles:
                if ego is None or obs.obstacle_id != ego.obstacle_id:
                    obs.draw(rnd)
            if ego is not None:
                ego.draw(rnd, ego_params)
            rnd.render(keep_static_artists=True)
            if ego_path is not None:
                ax.plot(ego_path[:, 0], ego_path[:, 1], color=EGO_COLOR, lw=1.0, ls="--", zorder=70)
            ax.set_axis_off()
            ax.set_title(f"{scenario.scenario_id}   t = {ts} ({ts * scenario.dt:.1f} s)", fontsize=9)
            fig.canvas.draw()
            frames.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
    finally:
        plt.close(fig)
    return frames


def write_gif(frames: Sequence[np.ndarray], path: str | Path, frame_seconds: float) -> Path:
    path = Path(path)
    iio.imwrite(path, np.stack(frames), extension=".gif", duration=int(round(frame_seconds * 1000)), loop=0)
    return path


def animate_plan(
    scenario: Scenario,
    problems: Optional[PlanningProblemSet],
    time_steps: Sequence[int],
    path: str | Path,
    ego_id: Optional[int] = None,
    ego_path: Optional[np.ndarray] = None,
    every: int = 1,
    mp4_path: Optional[str | Path] = None,
) -> Path:
    """Write ``path`` as a GIF of the scenario at ``time_steps[::every]`` (and ``mp4_path`` if ffmpeg exists)."""
    steps = list(time_steps)[::every]
    frames = render_frames(scenario, problems, steps, ego_id, ego_path)
    if mp4_path is not None:
        from .plots import write_mp4

        write_mp4(frames, mp4_path, 1.0 / (scenario.dt * every))
    return write_gif(frames, path, scenario.dt * every)
