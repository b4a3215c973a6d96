"""GIF animation of a scenario with the planned ego (:class:`commonupproad.commonroad.scene.Scene` frames).

The road is drawn once (:func:`commonupproad.commonroad.scene.draw_road`); per
frame only the vehicles move. The frame holds the ego's and every obstacle's path, has metre
axes and a legend. GIFs are written with Pillow (no ffmpeg); MP4 needs an
encoder (:func:`commonupproad.commonroad.plots.write_mp4`).
"""
from __future__ import annotations

from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from .scene import EGO_COLOR, Scene, vehicle_outline, write_gif

__all__ = ["EGO_COLOR", "animate_plan", "render_frames", "write_gif"]

#: the BMW 320i of CommonRoad (vehicle type 2), when no size is given
DEFAULT_VEHICLE_SIZE = (4.508, 1.61)


def render_frames(
    scenario,
    problems,
    time_steps: Sequence[int],
    ego_id: Optional[int] = None,
    ego_path: Optional[np.ndarray] = None,
    width: float = 8.0,
    dpi: int = 80,
    vehicle_size: tuple[float, float] = DEFAULT_VEHICLE_SIZE,
) -> list[np.ndarray]:
    """One RGB frame per time step: road, goal, obstacles and their paths, the ego and its path.

    ``ego_path`` (N, >= 3: x, y, theta per time step of ``time_steps``) draws the ego; ``ego_id`` is the
    ego's obstacle id when it was added to ``scenario`` (it is not drawn as an obstacle).
    """
    steps = [int(t) for t in time_steps]
    exclude = frozenset() if ego_id is None else frozenset({ego_id})
    extra = [ego_path[:, :2]] if ego_path is not None and len(ego_path) else []
    with Scene(scenario, problems, steps, exclude, extra, width=width, dpi=dpi,
               title=str(scenario.scenario_id)) as scene:
        ego = None
        if ego_path is not None and len(ego_path):
            scene.add_static_line(ego_path[:, :2], label="ego plan", color=EGO_COLOR, lw=1.0, ls="--", zorder=70)
            ego = scene.add_vehicle(label="ego", facecolor=EGO_COLOR, edgecolor=EGO_COLOR, lw=0.6, zorder=60)
        scene.finish_legend()
        frames = []
        for i, ts in enumerate(steps):
            if ego is not None:
                k = min(i, len(ego_path) - 1)
                s = ego_path[k]
                scene.place(ego, vehicle_outline(s[0], s[1], s[2], *vehicle_size))
            frames.append(scene.frame(ts))
    return frames


def animate_plan(
    scenario,
    problems,
    time_steps: Sequence[int],
    path: str | Path,
    ego_id: Optional[int] = None,
    ego_path: Optional[np.ndarray] = None,
    every: int = 1,
    mp4_path: Optional[str | Path] = None,
    vehicle_size: tuple[float, float] = DEFAULT_VEHICLE_SIZE,
) -> Path:
    """Write ``path`` as a GIF of the scenario at ``time_steps[::every]`` (and ``mp4_path`` if ffmpeg exists)."""
    steps = list(time_steps)[::every]
    frames = render_frames(scenario, problems, steps, ego_id,
                           None if ego_path is None else np.asarray(ego_path)[::every], vehicle_size=vehicle_size)
    if mp4_path is not None:
        from .plots import write_mp4

        write_mp4(frames, mp4_path, 1.0 / (scenario.dt * every))
    return write_gif(frames, path, scenario.dt * every)
