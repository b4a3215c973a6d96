"""The paper's two-circle collision test: ``declarations/circles.c`` is its one text (the radius, the two
centres and the pairwise distance test of ``geometry.circles``, under the paper's names), included by the
paper preset's model (``declarations/paper_model.c``: ``check_collision`` against the obstacle table) and
by the general model when a game uses it outside the paper preset (``declarations/paper_collision.c``:
``predicates._paper_collide`` with its prefilter, and ``_pairwise_paper`` between opponents).
"""
from __future__ import annotations

import numpy as np

from .data import Decl, dbl
from .skeleton import declaration


#: geometry.circles: paper_circle_radius, paper_circle_centres, paper_check_collision
CIRCLES = declaration("circles.c")
#: predicates._paper_collide and _pairwise_paper (CIRCLES included)
PAPER_COLLISION = declaration("paper_collision.c")


def paper_collision_decl(d: Decl, game) -> str:
    from .paper import ABSENT, _cm, obstacle_table

    veh = game.task.ego.vehicle
    rects = obstacle_table(game)
    d.comment("the paper's collision test: obstacles per time step T0 + i as [cx, cy, theta, length, width] x 100")
    d.double("THRESHOLD_CM", float(game.options.circle_threshold) * 100.0, "threshold between circle centres (cm)")
    d.lines.append(f"const int32_t EGO_L = {_cm(veh.length)};   // ego length (cm)")
    d.lines.append(f"const int32_t EGO_W = {_cm(veh.width)};    // ego width (cm)")
    d.int("ABSENT", ABSENT)
    d.int("MAXO", rects.shape[1])
    d.array("int32_t", "PREC", ["NT", "MAXO", 5], np.asarray(rects).tolist())
    return PAPER_COLLISION


__all__ = ["CIRCLES", "PAPER_COLLISION", "paper_collision_decl"]
