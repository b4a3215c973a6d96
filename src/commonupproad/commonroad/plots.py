"""Static figures of a plan: overview, speed/steering profile, strategy heatmap; optional MP4.

All figures use matplotlib's Agg backend and draw the road in commonroad-io's
MPRenderer colours through :class:`commonupproad.commonroad.scene.Scene` (metre axes
fitted to what is drawn, a legend under the map).  MP4 needs an
encoder (``imageio-ffmpeg`` or an ``ffmpeg`` executable); without one
:func:`write_mp4` returns ``None`` instead of failing.
"""
from __future__ import annotations

import importlib.util
import shutil
import subprocess
from pathlib import Path
from typing import Optional, Sequence

import matplotlib

matplotlib.use("Agg", force=False)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Polygon as MplPolygon  # noqa: E402

from ..errors import ArgumentError
from .pictures import heatmap_data  # noqa: E402,F401 -- the heatmap's data, drawn by heatmap_png
from .scene import EGO_COLOR  # noqa: E402
from .trajectory import EgoTrajectory  # noqa: E402

OBSTACLE_PATH_COLOR = "#1d4ed8"
GHOST_COLOR = "#f97316"


# ---------------------------------------------------------------- helpers
def _shape_center(shape) -> tuple[float, float]:
    center = getattr(shape, "center", None)
    if center is not None:
        return float(center[0]), float(center[1])
    shp = getattr(shape, "shapely_object", None)
    if shp is not None:
        c = shp.centroid
        return float(c.x), float(c.y)
    shapes = getattr(shape, "shapes", None)
    if shapes:
        cs = np.array([_shape_center(s) for s in shapes])
        return float(cs[:, 0].mean()), float(cs[:, 1].mean())
    raise ArgumentError(f"cannot locate the centre of {shape!r}")


def obstacle_paths(scenario, exclude_ids=frozenset()) -> dict[int, np.ndarray]:
    """Each dynamic obstacle's predicted centre path (K, 2): initial position, then its occupancies."""
    paths: dict[int, np.ndarray] = {}
    for obs in scenario.dynamic_obstacles:
        if obs.obstacle_id in exclude_ids:
            continue
        pts = [tuple(float(c) for c in obs.initial_state.position)]
        pred = obs.prediction
        occupancies = getattr(pred, "occupancy_set", None) or []
        for occ in sorted(occupancies, key=lambda o: o.time_step):
            try:
                pts.append(_shape_center(occ.shape))
            except ValueError:
                continue
        paths[obs.obstacle_id] = np.array(pts, dtype=float)
    return paths


def ego_rectangle_vertices(x: float, y: float, theta: float, length: float, width: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    hl, hw = 0.5 * length, 0.5 * width
    local = np.array([[-hl, -hw], [hl, -hw], [hl, hw], [-hl, hw]])
    return local @ np.array([[c, -s], [s, c]]).T + np.array([x, y])


def _save(fig, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


# ---------------------------------------------------------------- overview
def overview_png(
    scenario,
    problems,
    traj: EgoTrajectory,
    path: str | Path,
    fan: Optional[Sequence[EgoTrajectory]] = None,
    ghost_every: int = 8,
    vehicle_size: tuple[float, float] = (4.508, 1.61),
    dpi: int = 100,
    exclude_ids=frozenset(),
) -> Path:
    """The plan on the road: goal region, every vehicle where it is at the first time step, the obstacles'
    paths over the plan's time span, the ego path and optional sampled runs; metre axes fitted to what is
    drawn, and a legend of everything as it is drawn.

    ``fan``: further ego trajectories drawn as thin translucent paths with a translucent ghost outline every
    ``ghost_every`` time steps. ``exclude_ids``: obstacles not to draw (e.g. the ego when it was added to the
    scenario).
    """
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from .scene import PATH_COLOR, Scene, vehicle_outline

    fan = list(fan or [])
    steps = [int(t) for t in traj.time_steps]
    length, width = vehicle_size
    extra = [traj.states[:, :2]] + [g.states[:, :2] for g in fan]
    title = (f"{scenario.scenario_id}   time steps {steps[0]}..{steps[-1]}"
             + (f"   goal at {traj.goal_time_step}" if traj.goal_time_step is not None else ""))
    with Scene(scenario, problems, steps, exclude_ids, extra, width=10.0, dpi=dpi) as scene:
        ax = scene.ax
        for oid, p in scene.paths.items():
            if len(p):
                ax.annotate(str(oid), (p[0, 0], p[0, 1]), textcoords="offset points", xytext=(4, 4), fontsize=7,
                            color=PATH_COLOR, zorder=82)
        for g in fan:
            ax.plot(g.states[:, 0], g.states[:, 1], color=GHOST_COLOR, lw=0.7, alpha=0.45, zorder=84)
            for st in g.states[::max(1, ghost_every)]:
                ax.add_patch(MplPolygon(vehicle_outline(st[0], st[1], st[2], length, width), closed=True,
                                        facecolor=GHOST_COLOR, edgecolor=GHOST_COLOR, alpha=0.12, lw=0.5, zorder=83))
        if fan:
            scene.legend.append(Line2D([], [], color=GHOST_COLOR, lw=0.7, alpha=0.6,
                                       label=f"{len(fan)} sampled safe runs"))
        xy = traj.states
        ax.plot(xy[:, 0], xy[:, 1], color=EGO_COLOR, lw=1.8, zorder=90)
        ax.plot(xy[:, 0], xy[:, 1], ".", color=EGO_COLOR, ms=3, zorder=91)
        for st in xy[::max(1, ghost_every)][1:]:
            ax.add_patch(MplPolygon(vehicle_outline(st[0], st[1], st[2], length, width), closed=True,
                                    facecolor="none", edgecolor=EGO_COLOR, lw=0.8, zorder=92))
        scene.legend.append(Line2D([], [], color=EGO_COLOR, lw=1.8, marker=".", ms=3,
                                   label=f"ego plan (outline every {max(1, ghost_every)} steps)"))
        ego = scene.add_vehicle(facecolor=EGO_COLOR, edgecolor=EGO_COLOR, lw=0.8, zorder=93)
        scene.place(ego, vehicle_outline(xy[0, 0], xy[0, 1], xy[0, 2], length, width))
        scene.legend.append(Patch(facecolor=EGO_COLOR, edgecolor=EGO_COLOR, label=f"ego at t = {steps[0]}"))
        if traj.goal_time_step is not None:
            gi = min(int(np.searchsorted(traj.time_steps, traj.goal_time_step)), len(xy) - 1)
            ax.plot(xy[gi, 0], xy[gi, 1], "*", color="#facc15", mec="k", ms=12, zorder=94)
            scene.legend.append(Line2D([], [], marker="*", color="#facc15", mec="k", ms=10, ls="none",
                                       label="goal reached"))
        for h in scene.legend:
            if h.get_label() == "other vehicles":
                h.set_label(f"other vehicles at t = {steps[0]}")
        scene.finish_legend()
        return scene.snapshot(steps[0], path, title=title)


# ---------------------------------------------------------------- profile
def profile_png(traj: EgoTrajectory, path: str | Path, dt: float, dpi: int = 100) -> Path:
    """Speed (m/s) and steering angle (rad) against time (s), two stacked axes."""
    t = np.asarray(traj.time_steps, dtype=float) * dt
    fig, (ax_v, ax_d) = plt.subplots(2, 1, figsize=(8, 5), dpi=dpi, sharex=True)
    try:
        ax_v.plot(t, traj.states[:, 3], color=EGO_COLOR, lw=1.5)
        ax_v.set_ylabel("speed [m/s]")
        ax_v.grid(alpha=0.3)
        ax_d.plot(t, traj.steering_angles, color="#0f766e", lw=1.5)
        ax_d.set_ylabel("steering angle [rad]")
        ax_d.set_xlabel("time [s]")
        ax_d.grid(alpha=0.3)
        if traj.goal_time_step is not None:
            for ax in (ax_v, ax_d):
                ax.axvline(traj.goal_time_step * dt, color="#ca8a04", ls="--", lw=1, label="goal reached")
            ax_v.legend(fontsize=8)
        ax_v.set_title("ego speed and steering angle", fontsize=10)
        fig.tight_layout()
        return _save(fig, path)
    finally:
        plt.close(fig)


# ---------------------------------------------------------------- heatmap
def heatmap_png(game, graph, strategy, t: int, path: str | Path, resolution: Optional[float] = None,
                scenario=None, problems=None, dpi: int = 100, exclude_ids=frozenset(),
                data: Optional[dict] = None) -> Path:
    """How permissive the safe strategy is at layer ``t``: the number of actions it allows, over (x, y).

    Each dot is a position the ego can be at in layer ``t`` (time step ``game.time_step(t)``); its colour is
    the number of actions the strategy allows there (the largest over the states at that position: they
    differ in speed, heading, ...), 0 meaning no action is safe. The other vehicles are drawn where they are
    at that time step. ``scenario``/``problems`` default to reading ``game.task.source``.  ``data``: the
    :func:`heatmap_data` of ``(game, graph, strategy, t, resolution)`` with the strategy's name as ``"strategy"``,
    made beforehand (``game``, ``graph`` and ``strategy`` are then not used).
    """
    from matplotlib.patches import Patch

    from .scene import Scene

    if data is None:
        data = dict(heatmap_data(game, graph, strategy, t, resolution), strategy=strategy.name)
    if scenario is None:
        from ..scenario.loader import read_scenario

        scenario, problems = read_scenario(game.task.source)
    ts = int(data["time_step"])
    with Scene(scenario, problems, [ts], exclude_ids, [data["state_xy"]], width=10.0, dpi=dpi,
               obstacle_paths=False, right_margin=1.1) as scene:
        ax, fig = scene.ax, scene.fig
        n = data["n_actions"]
        cmap = plt.get_cmap("viridis", n + 1)
        norm = plt.Normalize(-0.5, n + 0.5)
        if resolution:
            r = float(resolution)
            for (cx, cy), c in zip(data["xy"], data["counts"]):
                ax.add_patch(plt.Rectangle((cx - r / 2, cy - r / 2), r, r, facecolor=cmap(norm(c)),
                                           edgecolor="none", alpha=0.8, zorder=95))
            sm = plt.cm.ScalarMappable(cmap=cmap, norm=norm)
        else:
            sm = ax.scatter(data["xy"][:, 0], data["xy"][:, 1], c=data["counts"], cmap=cmap, norm=norm, s=14,
                            edgecolors="k", linewidths=0.2, zorder=95)
        box = ax.get_position()
        cax = fig.add_axes([box.x1 + 0.015, box.y0, 0.015, box.height])
        cb = fig.colorbar(sm, cax=cax, ticks=range(n + 1))
        cb.set_label(f"actions allowed (of {n})", fontsize=7)
        cb.ax.tick_params(labelsize=6)
        for h in scene.legend:
            if h.get_label() == "other vehicles":
                h.set_label(f"other vehicles at time step {ts}")
        scene.legend.append(Patch(facecolor=cmap(norm(n)), edgecolor="k", lw=0.2,
                                  label="ego position in the strategy (colour: actions allowed, 0 = none safe)"))
        scene.finish_legend()
        unit = "cells" if resolution else "positions"
        return scene.snapshot(ts, path, title=(
            f"safe strategy '{data['strategy']}' at layer {t} (time step {ts}, {ts * scenario.dt:.1f} s): "
            f"{len(data['state_xy'])} states at {len(data['xy'])} {unit}"))


# ---------------------------------------------------------------- video
def mp4_encoder() -> Optional[str]:
    """'imageio-ffmpeg', 'ffmpeg' (an executable on PATH) or None."""
    if importlib.util.find_spec("imageio_ffmpeg") is not None:
        return "imageio-ffmpeg"
    if shutil.which("ffmpeg"):
        return "ffmpeg"
    return None


def _even(frames: np.ndarray) -> np.ndarray:
    h, w = frames.shape[1:3]
    return np.pad(frames, ((0, 0), (0, h % 2), (0, w % 2), (0, 0)), mode="edge")


def write_mp4(frames: Sequence[np.ndarray], path: str | Path, fps: float) -> Optional[Path]:
    """Write ``frames`` (RGB uint8) as H.264 MP4; None when no encoder is available or encoding fails."""
    encoder = mp4_encoder()
    if encoder is None or not len(frames):
        return None
    path = Path(path)
    try:
        stack = _even(np.stack([np.asarray(f)[..., :3] for f in frames]).astype(np.uint8))
        if encoder == "imageio-ffmpeg":
            import imageio.v2 as iio2

            iio2.mimwrite(path, list(stack), format="FFMPEG", fps=fps, codec="libx264", pixelformat="yuv420p",
                          macro_block_size=1)
        else:
            n, h, w, _ = stack.shape
            cmd = [shutil.which("ffmpeg"), "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24",
                   "-s", f"{w}x{h}", "-r", f"{fps:g}", "-i", "-", "-pix_fmt", "yuv420p", "-vcodec", "libx264",
                   str(path)]
            subprocess.run(cmd, input=stack.tobytes(), check=True, capture_output=True, timeout=300)
    except Exception:  # never fail on video
        return None
    return path if path.exists() and path.stat().st_size > 0 else None
