"""UPPAAL functions of the exported predicates: the engine's geometry kernels, operation by operation.

Each function names the kernel it mirrors; the arithmetic is written in the kernel's order so that
IEEE doubles give the same bits.  ``DBL_MAX`` stands for the kernels' ``inf`` start values (every
compared value is finite).  Corner arrays have ``MAXV`` entries so rectangles and obstacle pieces
share the separating-axis functions.
"""
from __future__ import annotations

from .skeleton import declaration

#: geometry.corners.vehicle_corners, geometry.sat (convex_overlap and helpers),
#: geometry.road_index (rects_on_road without the grid: the same segment test on every segment,
#: then the even-odd parity of the centre)
GEOMETRY = declaration("geometry.c")

#: nondeterministic opponents (game.opponents): _advance and the rectangle at an arc length (_interpolate)
OPPONENTS = declaration("opponents.c")

#: task.Goal.reached_many and TimedGame.distance_to_goal
GOAL = declaration("goal.c")
