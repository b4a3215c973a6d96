"""Scenario and game data of a non-paper game as UPPAAL ``const`` declarations (exact doubles).

Every double is written with ``repr`` (shortest round-trip text), so the model's constants are
bit-identical to the engine's arrays.  Arrays UPPAAL cannot declare empty get one inert padding
row (count 0 / ``*_N = 0``).
"""
from __future__ import annotations

import math
from typing import Callable, Iterable

import numpy as np

from ...errors import ArgumentError
from ...geometry.road_index import boundary_segments
from ...geometry.sat import SAT_TOL


def dbl(v: float) -> str:
    """A double literal that parses back to exactly ``v`` (finite values only)."""
    v = float(v)
    if not math.isfinite(v):
        raise ArgumentError(f"cannot export the non-finite value {v!r}")
    r = repr(v)
    return r if ("." in r or "e" in r) else r + ".0"


def arr(rows, fmt: Callable = str) -> str:
    """Nested sequences as a UPPAAL initialiser."""
    if isinstance(rows, (list, tuple, np.ndarray)):
        return "{" + ", ".join(arr(r, fmt) for r in rows) + "}"
    return fmt(rows)


def boolean(b) -> str:
    return "true" if b else "false"


class Decl:
    """Accumulates declaration lines."""

    def __init__(self) -> None:
        self.lines: list[str] = []

    def comment(self, text: str) -> None:
        self.lines.append("// " + text)

    def blank(self) -> None:
        self.lines.append("")

    def int(self, name: str, value: int, comment: str = "") -> None:
        self.lines.append(f"const int {name} = {int(value)};" + (f"   // {comment}" if comment else ""))

    def double(self, name: str, value: float, comment: str = "") -> None:
        self.lines.append(f"const double {name} = {dbl(value)};" + (f"   // {comment}" if comment else ""))

    def array(self, typ: str, name: str, dims: Iterable, values, fmt: Callable = str) -> None:
        shape = "".join(f"[{d}]" for d in dims)
        self.lines.append(f"const {typ} {name}{shape} = {arr(values, fmt)};")

    def text(self) -> str:
        return "\n".join(self.lines) + "\n"


def _pad_rows(rows: list, width: int, fill) -> list:
    return rows if rows else [[fill] * width]


# ------------------------------------------------------------------------------------------ road
def road_decl(d: Decl, game) -> None:
    road = game.predicates.road
    segs = np.asarray(road.segments, dtype=float)
    d.comment("drivable area: every boundary segment (xa, ya, xb, yb) in m, its bounds, the touching tolerance")
    d.int("NSEG", len(segs))
    d.array("double", "SEG", ["NSEG", 4], segs.tolist(), dbl)
    d.array("double", "ROAD_BOUNDS", [4], [float(b) for b in road.bounds], dbl)
    d.double("ROAD_TOL", road.tol, "a segment within this SAT gap of the ego makes it offroad")


# ------------------------------------------------------------------------------------- obstacles
def obstacle_decl(d: Decl, game, min_vertices: int = 4) -> int:
    """The replayed obstacles' convex pieces per time step T0 + i (CSR ``OBS_OFF``), with the engine's
    prefilter boxes (grown by margin + SAT_TOL) and bounding circles; returns ``MAXV`` (at least
    ``min_vertices``)."""
    table = game.predicates.table
    margin = float(game.options.safety_margin)
    nt = game.horizon * game.k + 1
    offs = [0]
    pieces: list[int] = []
    for i in range(nt):
        r = table.row(game.t0 + i)
        a, b = int(table.offsets[r]), int(table.offsets[r + 1])
        pieces.extend(range(a, b))
        offs.append(len(pieces))
    counts = [int(table.counts[p]) for p in pieces]
    maxv = max([4, int(min_vertices)] + counts)
    px, py, box, circ = [], [], [], []
    for p, k in zip(pieces, counts):
        poly = np.asarray(table.polys[p], dtype=float)
        xs = [float(v) for v in poly[:k, 0]] + [float(poly[k - 1, 0])] * (maxv - k)
        ys = [float(v) for v in poly[:k, 1]] + [float(poly[k - 1, 1])] * (maxv - k)
        px.append(xs)
        py.append(ys)
        x0, y0 = min(xs[:k]), min(ys[:k])
        x1, y1 = max(xs[:k]), max(ys[:k])
        box.append([x0 - margin - SAT_TOL, y0 - margin - SAT_TOL, x1 + margin + SAT_TOL, y1 + margin + SAT_TOL])
        circ.append([float(table.centres[p, 0]), float(table.centres[p, 1]), float(table.radii[p])])
    d.comment("obstacles replaying their predictions: convex pieces OBS_OFF[i] .. OBS_OFF[i+1]-1 at time step T0 + i")
    d.int("NT", nt, "time steps T0 .. T0 + MAXT * K")
    d.int("NP", len(pieces))
    d.int("NPX", max(1, len(pieces)), "array size (>= 1)")
    d.int("MAXV", maxv, "vertices per piece (rows past OBS_N repeat the last vertex)")
    d.array("int", "OBS_OFF", ["NT + 1"], offs)
    d.array("int", "OBS_N", ["NPX"], counts or [0])
    d.array("double", "OBS_X", ["NPX", "MAXV"], _pad_rows(px, maxv, 0.0), dbl)
    d.array("double", "OBS_Y", ["NPX", "MAXV"], _pad_rows(py, maxv, 0.0), dbl)
    d.array("double", "OBS_BOX", ["NPX", 4], _pad_rows(box, 4, 0.0), dbl)
    d.array("double", "OBS_CIRC", ["NPX", 3], _pad_rows(circ, 3, 0.0), dbl)
    return maxv


# ------------------------------------------------------------------------------------------ goal
def _flat_parts(shape) -> list:
    from ...scenario.shapes import ShapeGroup

    if isinstance(shape, ShapeGroup):
        out: list = []
        for s in shape.shapes:
            out.extend(_flat_parts(s))
        return out
    return [shape]


def goal_decl(d: Decl, game) -> None:
    """Goal states (time interval, velocity, orientation start/width, position parts), and the goal
    area's boundary (the union of all positions, as shapely's distance uses it) for ``dist_goal``."""
    from ...scenario.shapes import Circle
    from ...scenario.task import _angle_difference

    rows, parts, edges = [], [], []
    for g in game.task.goal.states:
        row = {"t": [int(math.ceil(g.time_step.start)), int(math.floor(g.time_step.end))],
               "hv": g.velocity is not None, "v": [0.0, 0.0], "ho": g.orientation is not None,
               "o": [0.0, 0.0], "hp": g.position is not None, "p0": len(parts), "np": 0}
        if g.velocity is not None:
            row["v"] = [float(g.velocity.start), float(g.velocity.end)]
        if g.orientation is not None:
            row["o"] = [float(g.orientation.start), float(_angle_difference(g.orientation.end, g.orientation.start))]
        if g.position is not None:
            for part in _flat_parts(g.position):
                if isinstance(part, Circle):
                    parts.append([2, 0, 0, float(part.center[0]), float(part.center[1]), float(part.radius)])
                else:
                    segs = boundary_segments(part.to_shapely())
                    parts.append([1, len(edges), len(segs), 0.0, 0.0, 0.0])
                    edges.extend(segs.tolist())
            row["np"] = len(parts) - row["p0"]
        rows.append(row)
    area = game.task.goal.position_area
    area_segs = boundary_segments(area).tolist() if area is not None else []
    d.comment("goal states (any one reached): time-step interval, velocity (m/s), orientation (start, width rad),")
    d.comment("position parts GOAL_P0 .. +GOAL_NP: kind 1 polygon (closed; edges GEDGE[e0 .. e0+ne-1]), 2 circle")
    d.int("NGOAL", len(rows))
    d.array("int", "GOAL_T", ["NGOAL", 2], [r["t"] for r in rows])
    d.array("bool", "GOAL_HAS_V", ["NGOAL"], [r["hv"] for r in rows], boolean)
    d.array("double", "GOAL_V", ["NGOAL", 2], [r["v"] for r in rows], dbl)
    d.array("bool", "GOAL_HAS_O", ["NGOAL"], [r["ho"] for r in rows], boolean)
    d.array("double", "GOAL_O", ["NGOAL", 2], [r["o"] for r in rows], dbl)
    d.array("bool", "GOAL_HAS_P", ["NGOAL"], [r["hp"] for r in rows], boolean)
    d.array("int", "GOAL_P0", ["NGOAL"], [r["p0"] for r in rows])
    d.array("int", "GOAL_NP", ["NGOAL"], [r["np"] for r in rows])
    d.int("NPART", max(1, len(parts)))
    d.array("int", "PART_KIND", ["NPART"], [int(p[0]) for p in parts] or [0])
    d.array("int", "PART_E0", ["NPART"], [int(p[1]) for p in parts] or [0])
    d.array("int", "PART_NE", ["NPART"], [int(p[2]) for p in parts] or [0])
    d.array("double", "PART_CIRC", ["NPART", 3], [p[3:] for p in parts] or [[0.0, 0.0, 0.0]], dbl)
    d.int("NGEDGE", max(1, len(edges)))
    d.array("double", "GEDGE", ["NGEDGE", 4], _pad_rows(edges, 4, 0.0), dbl)
    d.int("NAREA", len(area_segs), "boundary segments of the union of the goal positions (0: no position)")
    d.int("NAREAX", max(1, len(area_segs)), "array size (>= 1)")
    d.array("double", "AREA", ["NAREAX", 4], _pad_rows(area_segs, 4, 0.0), dbl)


# ------------------------------------------------------------------------------------- opponents
def opponent_decl(d: Decl, game) -> None:
    """Nondeterministic opponents: predicted path (vertices, cumulative arc, per-segment heading as the
    engine's numpy arctan2 computes it), rectangle, speed bound; the acceleration choices."""
    opp = game.opponents
    n = opp.count
    acc = [float(a) for a in game.options.opponent_accelerations] if n else [0.0]
    maxp = max([2] + [len(p.points) for p in opp.paths])
    pts_x, pts_y, arcs, heads, npts, dims = [], [], [], [], [], []
    for p in opp.paths:
        m = len(p.points)
        pad = maxp - m
        pts_x.append([float(v) for v in p.points[:, 0]] + [float(p.points[-1, 0])] * pad)
        pts_y.append([float(v) for v in p.points[:, 1]] + [float(p.points[-1, 1])] * pad)
        arcs.append([float(v) for v in p.arc] + [float(p.arc[-1])] * pad)
        p0, p1 = p.points[:-1], p.points[1:]
        th = np.arctan2(p1[:, 1] - p0[:, 1], p1[:, 0] - p0[:, 0])  # the engine's _interpolate heading
        heads.append([float(v) for v in th] + [0.0] * (maxp - 1 - len(th)))
        npts.append(m)
        dims.append([float(p.length), float(p.width), float(p.v_max)])
    d.comment("nondeterministic opponents: path vertices, cumulative arc length (m), segment headings,")
    d.comment("(length, width, v_max m/s); every period each picks one acceleration OPP_ACC[m] (uncontrollable)")
    d.int("NOPP", n)
    d.int("NOPPX", max(1, n), "array size (>= 1)")
    d.int("NACC", len(acc))
    d.array("double", "OPP_ACC", ["NACC"], acc, dbl)
    d.int("MAXP", maxp)
    d.array("int", "OPP_NP", ["NOPPX"], npts or [2])
    d.array("double", "OPP_PX", ["NOPPX", "MAXP"], pts_x or [[0.0] * maxp], dbl)
    d.array("double", "OPP_PY", ["NOPPX", "MAXP"], pts_y or [[0.0] * maxp], dbl)
    d.array("double", "OPP_ARC", ["NOPPX", "MAXP"], arcs or [[0.0] * maxp], dbl)
    d.array("double", "OPP_TH", ["NOPPX", "MAXP - 1"], heads or [[0.0] * (maxp - 1)], dbl)
    d.array("double", "OPP_DIM", ["NOPPX", 3], dims or [[0.0, 0.0, 0.0]], dbl)
