"""The plan's pictures -- plan.gif (and plan.mp4), overview.png, profile.png, heatmap.png, fan.gif -- drawn in
a forked process.

:class:`PictureProcess` is forked before the plan is searched. While the search runs, it imports matplotlib and
the drawing code (about half a second, on a core the search leaves mostly idle). Once the plan is known,
:meth:`PictureProcess.start` hands it a :class:`PictureJob`, which holds the plan and the strategy's picture
data, not the game. The process draws the pictures while the caller writes the other files and the
drivability checker runs. :func:`draw_pictures` draws the same pictures in the calling process; it is the
fallback when no process can be forked (a daemonic caller, or process limits).

The forked process keeps the scenario as read. The planned ego is drawn from its trajectory, so the pictures
are the same as those drawn from the scenario with the ego added as an obstacle and then excluded.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from ..errors import ArgumentError

GIF_FILE = "plan.gif"
MP4_FILE = "plan.mp4"
OVERVIEW_FILE = "overview.png"
PROFILE_FILE = "profile.png"
HEATMAP_FILE = "heatmap.png"
FAN_FILE = "fan.gif"


@dataclass(frozen=True)
class PictureJob:
    """What to draw for one plan: ``traj`` (an :class:`~.trajectory.EgoTrajectory`), the ego's size (length,
    width), time step ``dt``; ``gif`` every ``gif_every`` time steps (``mp4`` too); ``plots`` (overview and
    profile, with the ``heatmap`` data of :func:`heatmap_data` and the ``fan`` of sampled safe runs
    when the plan has a strategy; ``fan_gif``: fan.gif too); ``ego_id``: the planned ego's obstacle id where
    it was added to the scenario (not drawn as an obstacle)."""

    traj: object
    vehicle_size: tuple
    dt: float
    gif: bool = True
    gif_every: int = 1
    mp4: bool = False
    plots: bool = True
    heatmap: Optional[dict] = None
    heatmap_layer: int = 0
    fan: Optional[list] = None
    fan_gif: bool = False
    ego_id: Optional[int] = None


def heatmap_data(game, graph, strategy, t: int, resolution: Optional[float] = None) -> dict:
    """Allowed-action counts of the explored states of layer ``t``, aggregated over (x, y) by max.

    Returns ``state_xy`` (N, 2) and ``state_counts`` (N,) per state of the
    layer, ``xy`` (K, 2) / ``counts`` (K,) per distinct position (or per bin
    centre of a ``resolution`` m grid when given), ``inverse`` (N,) mapping
    each state to its cell, and ``allowed_sets`` (K,) bitmasks of the union
    of allowed actions per cell.
    """
    states = graph.layers[t]
    x, y, _, _ = game.dynamics.pose(game.ego_real(states))
    state_xy = np.column_stack([np.ravel(x), np.ravel(y)]).astype(float)
    n_actions = game.n_actions
    if t < len(strategy.allowed) and len(strategy.allowed[t]) == len(states):
        allowed = np.asarray(strategy.allowed[t], dtype=bool)
    else:  # the horizon layer: no decisions left
        allowed = np.zeros((len(states), n_actions), dtype=bool)
    state_counts = allowed.sum(axis=1).astype(int)
    bits = (allowed.astype(np.int64) << np.arange(allowed.shape[1], dtype=np.int64)).sum(axis=1)
    if resolution:
        keys = np.floor(state_xy / float(resolution)).astype(np.int64)
    else:
        keys = np.round(state_xy, 6)
    if len(keys):
        uniq, inverse = np.unique(keys, axis=0, return_inverse=True)
        inverse = np.ravel(inverse)
    else:
        uniq, inverse = np.zeros((0, 2)), np.zeros(0, dtype=np.int64)
    counts = np.zeros(len(uniq), dtype=int)
    np.maximum.at(counts, inverse, state_counts)
    sets = np.zeros(len(uniq), dtype=np.int64)
    np.bitwise_or.at(sets, inverse, bits)
    xy = (uniq + 0.5) * float(resolution) if resolution else uniq.astype(float)
    return {"t": t, "time_step": game.time_step(t), "state_xy": state_xy, "state_counts": state_counts,
            "xy": xy, "counts": counts, "inverse": inverse, "allowed_sets": sets, "n_actions": n_actions,
            "resolution": resolution}


def draw_pictures(scenario, problems, job: PictureJob, out: Path) -> tuple[dict[str, str], dict[str, float]]:
    """The job's pictures in ``out``: (outputs by kind, seconds of the ``gif`` and ``plots`` phases)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    outputs: dict[str, str] = {}
    seconds: dict[str, float] = {}
    traj, size = job.traj, tuple(job.vehicle_size)
    exclude = frozenset() if job.ego_id is None else frozenset({job.ego_id})
    if job.gif:
        from .animation import animate_plan

        t = time.perf_counter()
        animate_plan(scenario, problems, traj.time_steps, out / GIF_FILE, job.ego_id, traj.states,
                     every=job.gif_every, mp4_path=out / MP4_FILE if job.mp4 else None, vehicle_size=size)
        outputs["gif"] = str(out / GIF_FILE)
        if (out / MP4_FILE).exists():
            outputs["mp4"] = str(out / MP4_FILE)
        seconds["gif"] = time.perf_counter() - t
    if job.plots:
        from .plots import heatmap_png, overview_png, profile_png

        t = time.perf_counter()
        if job.heatmap is not None:
            outputs["heatmap"] = str(heatmap_png(None, None, None, job.heatmap_layer, out / HEATMAP_FILE,
                                                 scenario=scenario, problems=problems, exclude_ids=exclude,
                                                 data=job.heatmap))
        if job.fan is not None and job.fan_gif:
            from .fan import fan_gif

            outputs["fan"] = str(fan_gif(scenario, problems, job.fan, out / FAN_FILE, every=2, vehicle_size=size,
                                         exclude_ids=exclude))
        outputs["overview"] = str(overview_png(scenario, problems, traj, out / OVERVIEW_FILE, fan=job.fan,
                                               vehicle_size=size, exclude_ids=exclude))
        outputs["profile"] = str(profile_png(traj, out / PROFILE_FILE, job.dt))
        seconds["plots"] = time.perf_counter() - t
    return outputs, seconds


def _serve(conn, parent_end, scenario, problems, out: str) -> None:
    """The forked process: import the drawing code, wait for one job, draw it, send (outputs, seconds) or the
    exception it raised, end."""
    import os
    import signal

    parent_end.close()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # an interrupt is the caller's to handle: it ends this process
    try:
        from . import animation, plots  # noqa: F401 -- the import is the work done while the plan is searched
    except Exception:  # noqa: BLE001 -- the job's own import raises it again, and it is sent back
        pass
    try:
        job = conn.recv()
    except (EOFError, OSError):  # the caller closed: no job
        os._exit(0)
    try:
        got = ("ok", draw_pictures(scenario, problems, job, Path(out)))
    except BaseException as exc:  # noqa: BLE001 -- handed to the caller, which raises it
        got = ("error", exc)
    try:
        try:
            conn.send(got)
        except Exception:  # noqa: BLE001 -- an exception that does not pickle: its message goes instead
            conn.send(("error", RuntimeError(f"{type(got[1]).__name__}: {got[1]}")))
    except (OSError, EOFError):
        pass
    os._exit(0)


class PendingPictures:
    """The pictures being drawn; :meth:`result` waits for them."""

    def __init__(self, collect):
        self._collect = collect

    def result(self, ego_here: Optional[int] = None) -> tuple[dict[str, str], dict[str, float]]:
        """(outputs by kind, seconds per phase); raises what the drawing raised.  ``ego_here``: the planned ego's
        obstacle id in the calling process's scenario (the forked process's has no ego), not drawn as an
        obstacle should the pictures have to be drawn here after all."""
        return self._collect(ego_here)


class PictureProcess:
    """A forked process that imports the drawing code at once and draws one :class:`PictureJob` into ``out``
    (see the module's doc).  ``scenario`` and ``problems`` are those of the moment it is made.  Should the
    process be gone when the job is handed over, or die drawing it, the pictures are drawn in the calling
    process.  :meth:`close` ends an unused process."""

    def __init__(self, scenario, problems, out: str | Path, time_limit: float = 600.0):
        import multiprocessing as mp

        if not time_limit > 0:
            raise ArgumentError("PictureProcess: time_limit must be positive")
        self._scenario, self._problems, self._out = scenario, problems, Path(out)
        self._time_limit = float(time_limit)
        ctx = mp.get_context("fork")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(child, self._conn, scenario, problems, str(out)),
                                 daemon=True, name="pictures")
        self._proc.start()
        child.close()

    @classmethod
    def open(cls, scenario, problems, out) -> "Optional[PictureProcess]":
        """A process, or None where none can be forked (a daemonic caller, process limits)."""
        try:
            return cls(scenario, problems, out)
        except (OSError, AssertionError):
            return None

    def start(self, job: PictureJob) -> PendingPictures:
        """Hand ``job`` over."""
        def draw_here(ego_here):
            here = PictureJob(**{**job.__dict__, "ego_id": ego_here})
            return draw_pictures(self._scenario, self._problems, here, self._out)
        try:
            self._conn.send(job)
        except (OSError, ValueError):  # the process is gone
            self.close()
            return PendingPictures(draw_here)
        conn, limit = self._conn, self._time_limit

        def collect(ego_here):
            try:
                got = conn.recv() if conn.poll(limit) else None
            except (EOFError, OSError):
                got = None
            self.close()
            if got is None:  # the process died (the OOM killer, a crash in a native library): draw here
                return draw_here(ego_here)
            kind, value = got
            if kind == "error":
                raise value
            return value
        return PendingPictures(collect)

    def close(self) -> None:
        """End the process (at once if it has no job; a drawing job is stopped)."""
        try:
            self._conn.close()
        except OSError:
            pass
        proc = self._proc
        proc.join(0.5)
        if proc.is_alive():
            proc.kill()
            proc.join(1.0)
