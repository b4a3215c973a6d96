"""A scenario drawn once and re-drawn cheaply per time step: the frames of ``plan.gif`` and ``fan.gif``.

:class:`Scene` draws the road and the planning problem once (:func:`draw_road`,
in commonroad-io's MPRenderer colours), then keeps one matplotlib patch per obstacle (and per ego or
ghost vehicle) whose vertices it moves to each time step. The static picture
is cached as a bitmap and only the moving patches are drawn per frame
(matplotlib blitting), so a frame costs a few milliseconds instead of a full
redraw.

The frame is fitted to everything that moves in it (the ego's path and every
obstacle's predicted path over the shown time steps), the axes are in metres
and a legend names what is drawn, in the colours it is drawn in.
"""
from __future__ import annotations

from pathlib import Path
from typing import Optional, Sequence

import matplotlib

matplotlib.use("Agg", force=False)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Circle, Patch  # noqa: E402
from matplotlib.patches import Polygon as MplPolygon  # noqa: E402

EGO_COLOR = "#7b2cbf"
OBSTACLE_COLOR = "#1d7eea"  # MPRenderer's dynamic obstacle colour
OBSTACLE_EDGE = "#00478f"
STATIC_COLOR = "#d95558"  # MPRenderer's static obstacle colour
GOAL_COLOR = "#f1b514"  # MPRenderer's goal region colour
GOAL_EDGE = "#302404"
PATH_COLOR = "#1d4ed8"


def shape_polygons(shape) -> list[np.ndarray]:
    """The outline(s) of a commonroad-io shape as (K, 2) vertex arrays (circles as 24-gons)."""
    if shape is None:
        return []
    shapes = getattr(shape, "shapes", None)
    if shapes is not None:  # ShapeGroup
        return [p for s in shapes for p in shape_polygons(s)]
    vertices = getattr(shape, "vertices", None)
    if vertices is not None:
        return [np.asarray(vertices, dtype=float)[:, :2]]
    radius = getattr(shape, "radius", None)
    if radius is not None:
        a = np.linspace(0.0, 2.0 * np.pi, 24, endpoint=False)
        c = np.asarray(shape.center, dtype=float)
        return [np.column_stack([c[0] + radius * np.cos(a), c[1] + radius * np.sin(a)])]
    return []


def obstacle_outlines(obstacle, time_step: int) -> list[np.ndarray]:
    """The obstacle's occupied outline(s) at ``time_step`` (empty when it is not there)."""
    occ = obstacle.occupancy_at_time(int(time_step))
    return shape_polygons(occ.shape) if occ is not None else []


def obstacle_path(obstacle, time_steps: Sequence[int]) -> np.ndarray:
    """The centre of the obstacle's occupancy at each of ``time_steps`` where it exists, (K, 2)."""
    pts = []
    for ts in time_steps:
        outlines = obstacle_outlines(obstacle, ts)
        if outlines:
            pts.append(np.concatenate(outlines).mean(axis=0))
    return np.array(pts, dtype=float).reshape(-1, 2)


def vehicle_outline(x: float, y: float, theta: float, length: float, width: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    hl, hw = 0.5 * length, 0.5 * width
    local = np.array([[-hl, -hw], [hl, -hw], [hl, hw], [-hl, hw]])
    return local @ np.array([[c, -s], [s, c]]).T + np.array([x, y])


def fit_limits(points: Sequence[np.ndarray], margin: float = 5.0) -> Optional[list[float]]:
    """[x0, x1, y0, y1] holding every point with ``margin`` metres around, or None without points."""
    pts = [np.asarray(p, dtype=float).reshape(-1, 2) for p in points if p is not None and len(p)]
    if not pts:
        return None
    xy = np.concatenate(pts)
    xy = xy[np.all(np.isfinite(xy), axis=1)]
    if not len(xy):
        return None
    lo, hi = xy.min(axis=0) - margin, xy.max(axis=0) + margin
    return [float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])]


def figure_size(limits: Optional[list[float]], width: float, extra: float = 0.9,
                lo: float = 2.5, hi: float = 8.0) -> tuple[float, float]:
    """A figure width x height whose plot area has the aspect of ``limits``."""
    if limits is None:
        return (width, 0.6 * width)
    aspect = (limits[3] - limits[2]) / max(limits[1] - limits[0], 1e-6)
    return (width, float(np.clip(width * aspect + extra, lo, hi)))


class Layout:
    """A figure of ``width`` inches whose axes have the aspect of ``limits``, with room in inches for the
    title above and for the x label and ``legend_rows`` rows of a legend below."""

    LEFT, RIGHT, TOP, XLABEL, ROW = 0.6, 0.15, 0.35, 0.45, 0.17

    def __init__(self, limits: Optional[list[float]], width: float, legend_rows: int = 2,
                 min_height: float = 1.0, max_height: float = 6.0, right: Optional[float] = None):
        self.right = self.RIGHT if right is None else right
        plot_w = width - self.LEFT - self.right
        aspect = 0.6 if limits is None else (limits[3] - limits[2]) / max(limits[1] - limits[0], 1e-6)
        self.plot_h = float(np.clip(plot_w * aspect, min_height, max_height))
        self.bottom = self.XLABEL + legend_rows * self.ROW + 0.08
        self.size = (width, self.plot_h + self.TOP + self.bottom)

    def apply(self, fig) -> None:
        w, h = self.size
        fig.subplots_adjust(left=self.LEFT / w, right=1 - self.right / w, bottom=self.bottom / h,
                            top=1 - self.TOP / h)


def legend_below(fig, handles, ncol: int = 3, fontsize: int = 6):
    """The legend centred under the axes (outside the map, so it hides nothing)."""
    return fig.legend(handles=handles, loc="lower center", bbox_to_anchor=(0.5, 0.0), ncol=ncol,
                      fontsize=fontsize, frameon=False, handlelength=2.2, columnspacing=1.2)


ROAD_COLOR = "#c7c7c7"  # MPRenderer's lanelet fill
BOUND_COLOR = "#555555"  # MPRenderer's lanelet bounds
START_COLOR = "g"  # MPRenderer's initial state
#: line styles of commonroad-io's LineMarking values (by name); a marking not named here is drawn solid
_MARKING_STYLE = {"DASHED": "--", "BROAD_DASHED": "--", "NO_MARKING": None}


def lanelet_outline(lanelet) -> np.ndarray:
    """The lanelet as a closed outline (left bound, then the right bound backwards), (K, 2)."""
    return np.concatenate([np.asarray(lanelet.left_vertices, float)[:, :2],
                           np.asarray(lanelet.right_vertices, float)[::-1, :2]])


def road_outlines(lanelet_network) -> list[np.ndarray]:
    """Every lanelet's outline (:func:`lanelet_outline`)."""
    return [lanelet_outline(lanelet) for lanelet in lanelet_network.lanelets]


def road_bounds(lanelet_network) -> dict[Optional[str], list[np.ndarray]]:
    """The lanelets' bounds grouped by line style (``-``, ``--``; ``None``: no marking, not drawn); a bound two
    lanelets share is drawn once, in the style of a marking rather than of none."""
    seen: dict[bytes, Optional[str]] = {}
    lines: dict[bytes, np.ndarray] = {}
    for lanelet in lanelet_network.lanelets:
        for side in ("left", "right"):
            xy = np.asarray(getattr(lanelet, f"{side}_vertices"), float)[:, :2]
            marking = getattr(lanelet, f"line_marking_{side}_vertices", None)
            style = _MARKING_STYLE.get(getattr(marking, "name", ""), "-")
            key = np.round(xy if tuple(xy[0]) <= tuple(xy[-1]) else xy[::-1], 2).tobytes()
            if key not in seen or seen[key] is None:
                seen[key], lines[key] = style, xy
    grouped: dict[Optional[str], list[np.ndarray]] = {}
    for key, style in seen.items():
        grouped.setdefault(style, []).append(lines[key])
    return grouped


def goal_outlines(problems, lanelet_network) -> list[np.ndarray]:
    """The goal regions of every planning problem: their position shapes, or the goal lanelets' outlines."""
    out: list[np.ndarray] = []
    if problems is None:
        return out
    for problem in problems.planning_problem_dict.values():
        goal = problem.goal
        for i, state in enumerate(goal.state_list):
            polys = shape_polygons(getattr(state, "position", None))
            if not polys and goal.lanelets_of_goal_position:
                for lid in goal.lanelets_of_goal_position.get(i, []):
                    lanelet = lanelet_network.find_lanelet_by_id(lid)
                    if lanelet is not None:
                        polys.append(lanelet_outline(lanelet))
            out += polys
    return out


def draw_road(ax, scenario, problems, limits, time_step: int = 0) -> None:
    """The lanelet network (filled lanelets, their bounds by line marking), the goal regions and the initial
    states (a green arrow in the driving direction), in MPRenderer's colours: drawn with matplotlib
    collections directly (commonroad-io's renderer costs about half a second of imports and a set-up per
    picture)."""
    from matplotlib.collections import LineCollection, PolyCollection

    network = scenario.lanelet_network
    ax.add_collection(PolyCollection(road_outlines(network), closed=True, facecolors=ROAD_COLOR,
                                     edgecolors=ROAD_COLOR, linewidths=0.3, zorder=9))
    for style, lines in road_bounds(network).items():
        if style is not None:
            ax.add_collection(LineCollection(lines, colors=BOUND_COLOR, linewidths=1.5 if style == "-" else 1.0,
                                             linestyles="solid" if style == "-" else (0, (6, 6)), zorder=10))
    goals = goal_outlines(problems, network)
    if goals:
        ax.add_collection(PolyCollection(goals, closed=True, facecolors=GOAL_COLOR, edgecolors=GOAL_EDGE,
                                         linewidths=0.5, zorder=15))
    if problems is not None:
        for problem in problems.planning_problem_dict.values():
            start = problem.initial_state
            x, y = np.asarray(start.position, float)[:2]
            theta = float(getattr(start, "orientation", 0.0) or 0.0)
            v = float(getattr(start, "velocity", 0.0) or 0.0)
            length = max(2.0, 0.5 * abs(v))
            ax.add_patch(Circle((x, y), 1.0, facecolor=START_COLOR, edgecolor="none", zorder=11))
            ax.arrow(x, y, length * np.cos(theta), length * np.sin(theta), width=0.5, head_width=1.6,
                     head_length=1.4, length_includes_head=True, facecolor=START_COLOR, edgecolor=START_COLOR,
                     zorder=11)
    if limits is not None:
        ax.set_xlim(limits[0], limits[1])
        ax.set_ylim(limits[2], limits[3])
    else:
        ax.autoscale_view()


def metre_axes(ax, limits, fontsize: int = 7) -> None:
    """x/y in metres, equal aspect, fitted to ``limits``."""
    if limits is not None:
        ax.set_xlim(limits[0], limits[1])
        ax.set_ylim(limits[2], limits[3])
    ax.set_aspect("equal")
    ax.set_axis_on()
    ax.set_xlabel("x [m]", fontsize=fontsize)
    ax.set_ylabel("y [m]", fontsize=fontsize)
    ax.tick_params(labelsize=fontsize)


class Scene:
    """The road drawn once; obstacles and vehicles as patches moved per time step; frames as RGB arrays."""

    def __init__(self, scenario, problems, time_steps: Sequence[int], exclude_ids=frozenset(),
                 extra_points: Sequence[np.ndarray] = (), width: float = 8.0, dpi: int = 80,
                 obstacle_paths: bool = True, title: str = "", right_margin: Optional[float] = None):
        self.scenario = scenario
        self.time_steps = [int(t) for t in time_steps]
        self.title = title
        self.obstacles = [o for o in scenario.dynamic_obstacles if o.obstacle_id not in exclude_ids]
        statics = [o for o in scenario.static_obstacles if o.obstacle_id not in exclude_ids]
        self.paths = {o.obstacle_id: obstacle_path(o, self.time_steps) for o in self.obstacles}
        goals = []
        if problems is not None:
            for problem in problems.planning_problem_dict.values():
                for state in problem.goal.state_list:
                    goals += shape_polygons(getattr(state, "position", None))
        self.limits = fit_limits([*self.paths.values(), *extra_points, *goals,
                                  *(np.concatenate(shape_polygons(o.obstacle_shape)) for o in statics
                                    if shape_polygons(o.obstacle_shape))])
        self.layout = Layout(self.limits, width, legend_rows=2, right=right_margin)
        self.fig, self.ax = plt.subplots(figsize=self.layout.size, dpi=dpi)
        self.layout.apply(self.fig)
        draw_road(self.ax, scenario, problems, self.limits, self.time_steps[0] if self.time_steps else 0)
        metre_axes(self.ax, self.limits)
        self.legend: list = [Patch(facecolor=GOAL_COLOR, edgecolor=GOAL_EDGE, label="goal region"),
                             Line2D([], [], marker=">", color="g", ls="none", ms=6, label="ego start")]
        if obstacle_paths and any(len(p) > 1 for p in self.paths.values()):
            for p in self.paths.values():
                if len(p) > 1:
                    self.ax.plot(p[:, 0], p[:, 1], color=PATH_COLOR, lw=0.9, ls=":", alpha=0.8, zorder=40)
            self.legend.append(Line2D([], [], color=PATH_COLOR, lw=0.9, ls=":", label="obstacle paths"))
        for o in statics:
            for poly in shape_polygons(o.obstacle_shape):
                self.ax.add_patch(MplPolygon(poly, closed=True, facecolor=STATIC_COLOR, edgecolor="k", lw=0.5,
                                             zorder=45))
        if statics:
            self.legend.append(Patch(facecolor=STATIC_COLOR, edgecolor="k", label="static obstacles"))
        self._obstacle_patches: dict[int, list[MplPolygon]] = {o.obstacle_id: [] for o in self.obstacles}
        if self.obstacles:
            self.legend.append(Patch(facecolor=OBSTACLE_COLOR, edgecolor=OBSTACLE_EDGE, label="other vehicles"))
        self._moving: list = []
        # the scene's title is drawn once with the road; per frame only the short time text on the right
        self._static_title = self.ax.set_title(title, fontsize=9, loc="left") if title else None
        self._title = self.ax.set_title("", fontsize=9, loc="right" if title else "center")
        self._background = None

    # ---------------------------------------------------------------- building
    def add_static_line(self, xy: np.ndarray, label: Optional[str] = None, **style) -> None:
        self.ax.plot(xy[:, 0], xy[:, 1], **style)
        if label:
            self.legend.append(Line2D([], [], label=label, **{k: v for k, v in style.items() if k != "zorder"}))

    def add_vehicle(self, label: Optional[str] = None, **style) -> MplPolygon:
        """A moving vehicle patch (hidden until placed with :meth:`place`)."""
        patch = MplPolygon(np.zeros((4, 2)), closed=True, visible=False, animated=True, **style)
        self.ax.add_patch(patch)
        self._moving.append(patch)
        if label:
            self.legend.append(Patch(label=label, **{k: v for k, v in style.items() if k != "zorder"}))
        return patch

    @staticmethod
    def place(patch: MplPolygon, outline: Optional[np.ndarray]) -> None:
        if outline is None:
            patch.set_visible(False)
        else:
            patch.set_xy(outline)
            patch.set_visible(True)

    def finish_legend(self) -> None:
        """The legend under the map: every kind of thing drawn, as it is drawn (call before the first frame)."""
        legend_below(self.fig, self.legend, ncol=min(4, max(1, (len(self.legend) + 1) // 2)))

    # ---------------------------------------------------------------- frames
    def _obstacles_at(self, ts: int) -> None:
        for o in self.obstacles:
            outlines = obstacle_outlines(o, ts)
            patches = self._obstacle_patches[o.obstacle_id]
            while len(patches) < len(outlines):
                p = MplPolygon(np.zeros((4, 2)), closed=True, facecolor=OBSTACLE_COLOR, edgecolor=OBSTACLE_EDGE,
                               lw=0.6, zorder=50, animated=True)
                self.ax.add_patch(p)
                patches.append(p)
                self._moving.append(p)
            for k, p in enumerate(patches):
                self.place(p, outlines[k] if k < len(outlines) else None)

    def frame(self, ts: int, title: Optional[str] = None) -> np.ndarray:
        """The RGB frame at ``ts``; vehicles must have been placed for it before."""
        canvas = self.fig.canvas
        self._obstacles_at(ts)
        self._title.set_animated(True)
        self._title.set_text(title if title is not None else self._time_text(ts))
        if self._background is None:
            canvas.draw()  # everything that is not animated
            self._background = canvas.copy_from_bbox(self.fig.bbox)
        else:
            canvas.restore_region(self._background)
        for artist in sorted(self._moving, key=lambda a: a.get_zorder()):
            if artist.get_visible():
                self.ax.draw_artist(artist)
        self.fig.draw_artist(self._title)
        return np.asarray(canvas.buffer_rgba())[..., :3].copy()

    def snapshot(self, ts: int, path: str | Path, title: Optional[str] = None, dpi: Optional[int] = None) -> Path:
        """Save the scene at ``ts`` as a still picture (PNG): every placed vehicle where it is at ``ts``."""
        self._obstacles_at(ts)
        for artist in self._moving:
            artist.set_animated(False)
        self._title.set_animated(False)
        if title is not None and self._static_title is not None:  # the given title replaces the scene's
            self._static_title.set_text("")
        self._title.set_text(title if title is not None else self._time_text(ts))
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        self.fig.savefig(path, dpi=dpi)
        return path

    def _time_text(self, ts: int) -> str:
        """The frame's time: with a scene title (drawn once on the left) only the time step and seconds."""
        return f"t = {ts} ({ts * self.scenario.dt:.1f} s)"

    def close(self) -> None:
        plt.close(self.fig)

    def __enter__(self) -> "Scene":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def write_gif(frames: Sequence[np.ndarray], path: str | Path, frame_seconds: float) -> Path:
    """An animated GIF with one shared palette (quantised once, not per frame)."""
    from PIL import Image

    path = Path(path)
    frames = [np.asarray(f, dtype=np.uint8) for f in frames]
    if not frames:
        from ..errors import ArgumentError

        raise ArgumentError("a GIF needs at least one frame")
    # the palette from a sample of frames, so colours that appear later are in it too
    sample = np.concatenate([frames[i] for i in np.linspace(0, len(frames) - 1, min(4, len(frames))).astype(int)])
    palette = Image.fromarray(sample).quantize(colors=255, method=Image.Quantize.MEDIANCUT)
    images = [Image.fromarray(f).quantize(palette=palette, dither=Image.Dither.NONE) for f in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=int(round(frame_seconds * 1000)),
                   loop=0, optimize=False, disposal=1)
    return path
