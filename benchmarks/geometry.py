"""Throughput of the numba geometry kernels vs vectorised shapely on real shared scenarios.

Prints rectangles per second for ``rects_on_road`` (RoadIndex) vs shapely
``covered_by`` on the same rectangles, and for ``rects_collide``
(ObstacleTable) vs shapely ``intersects`` / ``dwithin`` against the union
of the obstacles at one time step.  Numba compilation is excluded (warm-up call).

Usage: python benchmarks/geometry.py [--shared ../shared] [-n 200000]
"""
from __future__ import annotations

import argparse
import math
import os
import platform
import time
from pathlib import Path

import numpy as np
import shapely

from commonupproad.geometry.corners import vehicle_corners
from commonupproad.geometry.obstacles import ObstacleTable
from commonupproad.geometry.road_index import RoadIndex
from commonupproad.scenario import load_task

ROAD_SCENARIOS = ["ZAM_Over-1_1", "DEU_Muc-3_1_T-1", "USA_Lanker-2_23_T-1", "DEU_Hhr-1_1"]
COLLIDE_SCENARIOS = ["ZAM_Tutorial-1_2_T-1", "USA_Lanker-2_23_T-1"]


def best_of(fn, repeats: int = 3) -> float:
    best = math.inf
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def find(shared: Path, name: str) -> Path | None:
    for sub in ("paper", "dev"):
        f = shared / "scenarios" / sub / f"{name}.xml"
        if f.exists():
            return f
    return None


def near_centre_lines(task, rng, n, lateral=2.2):
    lanelets = task.road.lanelets
    picks = rng.integers(0, len(lanelets), n)
    pts = np.empty((n, 3))
    for i, k in enumerate(picks):
        cv = lanelets[k].center_vertices
        j = rng.integers(0, len(cv) - 1)
        d = cv[j + 1] - cv[j]
        p = cv[j] + rng.uniform() * d
        h = math.atan2(d[1], d[0])
        off = rng.normal(0, lateral)
        pts[i] = (p[0] - off * math.sin(h), p[1] + off * math.cos(h), h + rng.normal(0, 0.3))
    v = task.ego.vehicle
    return vehicle_corners(pts[:, 0].copy(), pts[:, 1].copy(), pts[:, 2].copy(), v.length, v.width)


def bench_road(name: str, task, n: int, rng) -> None:
    area = task.road.drivable_area
    t = time.perf_counter()
    index = RoadIndex.from_area(area)
    build = time.perf_counter() - t
    corners = near_centre_lines(task, rng, n)
    index.on_road(corners[:10])  # warm-up (compilation / cache load)
    k = best_of(lambda: index.on_road(corners))
    polys = shapely.polygons(corners)
    shapely.prepare(area)
    s = best_of(lambda: shapely.covered_by(polys, area))
    sp = best_of(lambda: shapely.covered_by(shapely.polygons(corners), area))
    got, ref = index.on_road(corners), shapely.covered_by(polys, area)
    st = index.stats()
    x0, y0, x1, y1 = area.bounds
    print(f"  {name:24s} lanelets {len(task.road.lanelets):4d}  area {x1 - x0:6.0f} x {y1 - y0:5.0f} m"
          f"  boundary segs {st['segments']:4d}  grid {index.nx}x{index.ny} @ {index.cell:.1f} m"
          f" (boundary cells {st['boundary'] / st['cells']:.0%}), build {build * 1e3:.0f} ms")
    print(f"      rects_on_road {n / k / 1e6:7.2f} M rect/s | shapely covered_by {n / s / 1e6:6.3f} M rect/s"
          f" (with polygon construction {n / sp / 1e6:6.3f}) | speed-up x{s / k:.0f}"
          f" | on-road {got.mean():.0%}, disagreements {int((got != ref).sum())}")


def bench_collide(name: str, task, n: int, rng) -> None:
    ts = max(range(task.prediction_horizon + 1),
             key=lambda t: sum(o.occupancy_at(t) is not None for o in task.dynamic_obstacles))
    table = ObstacleTable.from_task(task, [ts])
    polys_t, counts_t = table.slice(ts)
    centres = table.centres[table.offsets[0]:table.offsets[1]]
    k = rng.integers(0, len(centres), n)
    xs = centres[k, 0] + rng.normal(0, 6.0, n)
    ys = centres[k, 1] + rng.normal(0, 6.0, n)
    v = task.ego.vehicle
    corners = vehicle_corners(xs, ys, rng.uniform(-np.pi, np.pi, n), v.length, v.width)
    table.collide(corners[:10], ts, 0.5)
    geoms = [s.to_shapely() for s in (o.shape for o in task.static_obstacles)]
    geoms += [o.occupancy_at(ts).to_shapely() for o in task.dynamic_obstacles if o.occupancy_at(ts) is not None]
    union = shapely.union_all(geoms)
    shapely.prepare(union)
    rects = shapely.polygons(corners)
    print(f"  {name:24s} step {ts}: {len(polys_t)} obstacle pieces")
    for margin in (0.0, 0.5):
        kt = best_of(lambda: table.collide(corners, ts, margin))
        if margin > 0:
            st = best_of(lambda: shapely.dwithin(rects, union, margin))
            ref = shapely.dwithin(rects, union, margin)
        else:
            st = best_of(lambda: shapely.intersects(rects, union))
            ref = shapely.intersects(rects, union)
        got = table.collide(corners, ts, margin)
        print(f"      margin {margin:.1f}: rects_collide {n / kt / 1e6:6.2f} M rect/s | shapely {n / st / 1e6:6.3f}"
              f" M rect/s | speed-up x{st / kt:.0f} | colliding {got.mean():.0%}, disagreements"
              f" {int((got != ref).sum())}")


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return ""


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--shared", default=str(Path(__file__).resolve().parents[2] / "shared"))
    ap.add_argument("-n", type=int, default=200_000, help="rectangles per scenario")
    args = ap.parse_args()
    shared = Path(args.shared)
    print(f"machine: {platform.processor() or platform.machine()} ({cpu_model()}), {os.cpu_count()} CPUs, "
          f"python {platform.python_version()}, shapely {shapely.__version__} (GEOS {shapely.geos_version_string})")
    rng = np.random.default_rng(0)
    RoadIndex.from_area(shapely.box(0, 0, 10, 10))  # load the compiled build kernels before timing builds
    print(f"offroad: {args.n} vehicle rectangles near lanelet centre lines (lateral sd 2.2 m), single thread")
    for name in ROAD_SCENARIOS:
        f = find(shared, name)
        if f is None:
            print(f"  {name}: not found under {shared}")
            continue
        bench_road(name, load_task(f), args.n, rng)
    print(f"collide: {args.n} vehicle rectangles near obstacles at the busiest time step")
    for name in COLLIDE_SCENARIOS:
        f = find(shared, name)
        if f is None:
            print(f"  {name}: not found under {shared}")
            continue
        bench_collide(name, load_task(f), args.n, rng)


if __name__ == "__main__":
    main()
