"""UPPAAL functions and data of continuous-time checking (``GameOptions.time == "continuous"``).

They mirror, operation by operation, ``geometry.swept`` (hull of two rectangles, ``convex_within``,
``swept_collide``), ``geometry.road_index.polys_on_road`` (without the grid: every boundary segment, then
the even-odd parity of the vertex mean, as the sampled export's ``on_road``), ``geometry.chord`` and
``Dynamics.chord_bounds``.  The swept obstacle pieces are ``SweptObstacleTable``'s, per interval
[T0 + i, T0 + i + 1] (CSR ``SW_OFF``), with the engine's prefilter boxes.
"""
from __future__ import annotations

import numpy as np

from ...geometry.sat import SAT_TOL
from .data import Decl, _pad_rows, dbl
from .skeleton import declaration

SWEPT = declaration("swept.c")

#: Dynamics.chord_bounds of each model (geometry.chord), in the kernel's operation order
CHORD_KS = declaration("chord_ks.c")

CHORD_UNICYCLE = declaration("chord_unicycle.c")


def swept_functions(game) -> str:
    """The continuous-time UPPAAL functions of this game's model."""
    return SWEPT.replace("// @chord_bound\n", CHORD_KS if game.dynamics.kind == "ks" else CHORD_UNICYCLE)


#: the period loop of ``step`` in continuous time (replaces the per-sample check_pose)
STEP_CONTINUOUS = r"""
    for (i = 0; i < NE; i++) s0[i] = q[i] * RES[i];
    for (j = 0; j < K; j++) {
        ts = T0 + t * K + j + 1;
        for (i = 0; i < NE; i++) s1[i] = sub[j][i];
        fo = false; fc = false;
        check_swept(t * K + j, a, s0, s1, fo, fc);
        for (i = 0; i < NE; i++) s0[i] = s1[i];
"""


def swept_pieces(game) -> tuple[list[int], list[int]]:
    """(CSR offsets over the intervals T0 + i, i < MAXT * K; piece rows of the swept table)."""
    table = game.predicates.swept
    offs, pieces = [0], []
    for i in range(game.horizon * game.k):
        r = table.rows[game.t0 + i]
        pieces.extend(range(int(table.offsets[r]), int(table.offsets[r + 1])))
        offs.append(len(pieces))
    return offs, pieces


def swept_max_vertices(game) -> int:
    """Vertices the continuous export needs per piece: the ego hull (8) and the swept pieces."""
    table = game.predicates.swept
    _, pieces = swept_pieces(game)
    return max([8] + [int(table.counts[p]) for p in pieces])


def swept_decl(d: Decl, game, maxv: int) -> None:
    """The swept obstacle pieces per interval, their prefilter boxes and growths, and the chord constants."""
    from ...geometry.chord import RK4_SLACK, centre_reach, rear_axle_reach, rounding_slack

    table = game.predicates.swept
    margin = float(game.options.safety_margin)
    offs, pieces = swept_pieces(game)
    px, py, box, grow, counts = [], [], [], [], []
    for p in pieces:
        k = int(table.counts[p])
        poly = np.asarray(table.polys[p], dtype=float)
        xs = [float(v) for v in poly[:k, 0]] + [float(poly[k - 1, 0])] * (maxv - k)
        ys = [float(v) for v in poly[:k, 1]] + [float(poly[k - 1, 1])] * (maxv - k)
        f = float(table.inflate[p])
        g = f + margin + SAT_TOL  # as swept_collide: pinflate + margin + SAT_TOL
        box.append([min(xs[:k]) - g, min(ys[:k]) - g, max(xs[:k]) + g, max(ys[:k]) + g])
        px.append(xs)
        py.append(ys)
        grow.append(f)
        counts.append(k)
    d.comment("continuous time: swept obstacle pieces SW_OFF[i] .. SW_OFF[i+1]-1 over [T0 + i, T0 + i + 1]")
    d.int("NTS", game.horizon * game.k, "intervals T0 .. T0 + MAXT * K - 1")
    d.int("NSWX", max(1, len(pieces)), "array size (>= 1)")
    d.array("int", "SW_OFF", ["NTS + 1"], offs)
    d.array("int", "SW_N", ["NSWX"], counts or [0])
    d.array("double", "SW_X", ["NSWX", "MAXV"], _pad_rows(px, maxv, 0.0), dbl)
    d.array("double", "SW_Y", ["NSWX", "MAXV"], _pad_rows(py, maxv, 0.0), dbl)
    d.array("double", "SW_BOX", ["NSWX", 4], _pad_rows(box, 4, 0.0), dbl)
    d.array("double", "SW_GROW", ["NSWX"], grow or [0.0], dbl)
    veh = game.task.ego.vehicle
    o = game.options
    slack = rounding_slack(o.position_resolution, o.angle_resolution, veh.length, veh.width)
    if game.dynamics.kind == "ks":
        d.double("CHORD_REACH", rear_axle_reach(veh.length, veh.width, veh.b), "rear axle to farthest corner (m)")
        d.double("CHORD_SLACK", slack + RK4_SLACK, "rounding and RK4 slack (m)")
    else:
        d.double("CHORD_REACH", centre_reach(veh.length, veh.width), "centre to farthest corner (m)")
        d.double("CHORD_SLACK", slack, "rounding slack (m)")
