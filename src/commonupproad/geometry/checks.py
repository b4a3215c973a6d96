"""Safety predicates at a sample: offroad and collide, on shapely 2 (vectorised).

* offroad: the vehicle rectangle is not covered by the drivable area (the
  union of all lanelets), so straddling two lanelets is on the road.
* collide: the vehicle rectangle comes within ``margin`` metres of a static
  obstacle or of a dynamic obstacle's occupancy at that time step (exact
  oriented-rectangle geometry; obstacles outside their prediction are absent).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely

from ..scenario.task import PlanningTask
from .corners import vehicle_corners


@dataclass(eq=False)
class SafetyChecker:
    task: PlanningTask
    margin: float = 0.0
    length: float | None = None
    width: float | None = None
    _obstacles_at: dict = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        v = self.task.ego.vehicle
        self.length = v.length if self.length is None else self.length
        self.width = v.width if self.width is None else self.width
        self._road = self.task.road.drivable_area
        shapely.prepare(self._road)
        static = [o.shape.to_shapely() for o in self.task.static_obstacles]
        self._static = shapely.union_all(static) if static else None

    def rectangles(self, states: np.ndarray) -> np.ndarray:
        """Shapely polygons of the vehicle at states (N, >=3) = [x, y, theta, ...]."""
        s = np.ascontiguousarray(states[:, :3], dtype=float)
        corners = vehicle_corners(s[:, 0].copy(), s[:, 1].copy(), s[:, 2].copy(), self.length, self.width)
        return shapely.polygons(corners)

    def obstacles_at(self, time_step: int):
        """Union of every obstacle occupying space at ``time_step`` (prepared), or None."""
        if time_step not in self._obstacles_at:
            geoms = [] if self._static is None else [self._static]
            for o in self.task.dynamic_obstacles:
                occ = o.occupancy_at(time_step)
                if occ is not None:
                    geoms.append(occ.to_shapely())
            g = shapely.union_all(geoms) if geoms else None
            if g is not None:
                shapely.prepare(g)
            self._obstacles_at[time_step] = g
        return self._obstacles_at[time_step]

    def offroad(self, rects: np.ndarray) -> np.ndarray:
        return ~shapely.covered_by(rects, self._road)

    def collide(self, rects: np.ndarray, time_step: int) -> np.ndarray:
        obs = self.obstacles_at(time_step)
        if obs is None:
            return np.zeros(len(rects), dtype=bool)
        if self.margin > 0:
            return shapely.dwithin(rects, obs, self.margin)
        return shapely.intersects(rects, obs)

    def unsafe(self, states: np.ndarray, time_step: int) -> tuple[np.ndarray, np.ndarray]:
        """(offroad, collide) boolean arrays for states at one scenario time step."""
        rects = self.rectangles(states)
        return self.offroad(rects), self.collide(rects, time_step)
