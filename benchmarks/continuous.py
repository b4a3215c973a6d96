"""Continuous vs sampled time checking on the shared scenarios, measured in one run.

For every shared scenario (``paper/`` and ``dev/``, the first planning problem) ``run_plan`` runs with the
default options twice, ``--time sampled`` and ``--time continuous`` (gif and plots off, validation on), in
this process, one after the other per file.  Printed per scenario and mode: the verdict, the plan time
(report ``seconds.total`` minus the validation), states explored and states per second, the drivability
checker's verdicts (valid_solution's four checks and its OBB-sum continuous collision check) and the
violations of a shapely dense check at 20 linearly interpolated sub-steps between time steps
(``commonroad.dense_check``).  ``--perturb N`` adds N perturbed copies of every file (initial speed scaled
by 0.9..1.1 and the start moved by up to 0.3 m, seeded), written to a temporary directory.

Every plan the OBB-sum check flags is explained: the interval and obstacle whose OBB sums meet, and the least
distance (shapely) between the ego and that obstacle over 100 sub-steps of the interval, both interpolated
linearly.  One unmeasured plan per mode on the first file loads the compiled kernels first.  The summary is
printed per set (the shared files, the perturbed copies) with the load average.

Usage: python benchmarks/continuous.py [--shared ../shared] [--only NAME] [--perturb N [--fresh-only]] [--seed S]
"""
from __future__ import annotations

import argparse
import os
import platform
import statistics
import tempfile
import warnings
from pathlib import Path

import numpy as np


def _files(shared: Path, only):
    files = sorted((shared / "scenarios").glob("*/*.xml"))
    return [f for f in files if not only or only in f.name]


def _perturbed(path: Path, out: Path, rng) -> Path:
    from commonroad.common.file_writer import CommonRoadFileWriter, OverwriteExistingFile

    from commonupproad.scenario.loader import read_scenario

    scenario, problems = read_scenario(path)
    pp = next(iter(problems.planning_problem_dict.values()))
    s = pp.initial_state
    s.velocity = float(s.velocity) * float(rng.uniform(0.9, 1.1))
    s.position = np.asarray(s.position, dtype=float) + rng.uniform(-0.3, 0.3, 2)
    target = out / f"{path.stem}-p{rng.integers(1 << 30)}.xml"
    CommonRoadFileWriter(scenario, problems, author="benchmark", affiliation="", source="perturbed",
                         tags=set()).write_to_file(str(target), OverwriteExistingFile.ALWAYS)
    return target


def _solution_poses(path):
    from commonroad.common.solution import CommonRoadSolutionReader

    sol = CommonRoadSolutionReader.open(str(path))
    states = sol.planning_problem_solutions[0].trajectory.state_list
    return [s.time_step for s in states], np.array([[*s.position, s.orientation] for s in states])


def run(path: Path, time: str, work: Path) -> dict:
    from commonupproad.commonroad.dense_check import dense_violations
    from commonupproad.errors import InputError
    from commonupproad.game.options import preset
    from commonupproad.planning import run_plan
    from commonupproad.scenario import load_task

    out = work / f"{path.stem}-{time}"
    try:
        rep = run_plan(path, out, options=preset("default", time=time), gif=False, plots=False)
    except InputError as exc:
        return {"verdict": f"input error: {exc}"}
    secs = rep.seconds
    plan_s = secs.get("total", 0.0) - secs.get("validation", 0.0)
    states = int(rep.search.get("states", 0) or 0)
    row = {"verdict": rep.verdict, "plan_s": plan_s, "states": states,
           "states_per_s": states / max(plan_s, 1e-9), "valid": rep.validation.get("valid"),
           "checks": {c["name"]: c["verdict"] for c in rep.validation.get("checks", [])}, "dense": None}
    if rep.safe and "solution" in rep.outputs:
        task = load_task(path)
        steps, poses = _solution_poses(rep.outputs["solution"])
        v = dense_violations(task, steps, poses, substeps=20)
        row["dense"] = len(v)
        row["dense_first"] = (f"{v[0].kind} at {v[0].time:.2f}" + (f" with {v[0].obstacle_id}" if v[0].obstacle_id
                                                                  else "")) if v else ""
        if row["checks"].get("continuous collision") == "fail":
            try:
                row["obb_flags"] = obb_flags(path, rep.outputs["solution"])
            except Exception as exc:  # noqa: BLE001 - the figures of the other files still count
                row["obb_flags"] = [(-1, f"not explained ({type(exc).__name__}: {exc})", float("nan"))]
    return row


def obb_flags(path: Path, solution_path) -> list[tuple[int, str, float]]:
    """Where the drivability checker's OBB-sum volumes of the ego and of an obstacle meet: (interval start step,
    obstacle, least distance (m) between the ego and the obstacle over 100 linearly interpolated sub-steps of
    the interval; 0 when they touch)."""
    import shapely
    from commonroad.common.solution import CommonRoadSolutionReader
    from commonroad_dc.collision.collision_detection.pycrcc_collision_dispatch import create_collision_object
    from commonroad_dc.feasibility import solution_checker as sc

    from commonupproad.commonroad.dense_check import _interpolated, _rect, _wrap
    from commonupproad.commonroad.validation import _aligned, _swept
    from commonupproad.scenario import load_task
    from commonupproad.scenario.loader import read_scenario

    scenario, problems = read_scenario(path)
    solution = CommonRoadSolutionReader.open(str(solution_path))
    pps = solution.planning_problem_solutions[0]
    ego = sc._create_pp_solution_collision_object(problems, pps, scenario.dt)
    ego_swept = _swept(ego)
    last = ego.time_end_idx()
    task = load_task(path)
    steps, poses = _solution_poses(solution_path)
    at = {t: i for i, t in enumerate(steps)}
    veh = task.ego.vehicle
    out = []
    for obs in list(scenario.static_obstacles) + list(scenario.dynamic_obstacles):
        tvo = create_collision_object(obs)
        static = obs in scenario.static_obstacles
        if not static:
            try:
                tvo = _aligned(tvo, _swept(tvo), last)
            except Exception:  # noqa: BLE001 - not rectangles: its occupancies, as the check does
                pass
        for t in range(ego_swept.time_start_idx(), ego_swept.time_end_idx() + 1):
            other = tvo if static else (tvo.obstacle_at_time(t) if tvo.time_start_idx() <= t <= tvo.time_end_idx()
                                        else None)
            if other is None or not ego_swept.obstacle_at_time(t).collide(other):
                continue
            i = at.get(t)
            least = float("nan")
            if i is not None and i + 1 < len(steps):
                p0, p1 = poses[i], poses[i + 1]
                dists = []
                for j in range(101):
                    lam = j / 100
                    e = _rect(*(p0[:2] + lam * (p1[:2] - p0[:2])), p0[2] + lam * _wrap(p1[2] - p0[2]), veh.length,
                              veh.width)
                    o = (task_obstacle(task, obs.obstacle_id).shape.to_shapely() if static else
                         _interpolated(task_obstacle(task, obs.obstacle_id).occupancy_at(t),
                                       task_obstacle(task, obs.obstacle_id).occupancy_at(t + 1), lam))
                    if o is not None:
                        dists.append(shapely.distance(e, o))
                least = min(dists) if dists else float("nan")
            out.append((t, f"{'static ' if static else ''}obstacle {obs.obstacle_id}", least))
    return sorted(out)


def task_obstacle(task, oid: int):
    for o in list(task.static_obstacles) + list(task.dynamic_obstacles):
        if o.id == oid:
            return o
    raise KeyError(oid)


def summary(name: str, rows: list[tuple[str, dict]]) -> None:
    """Per set of files: plan-time ratios, states per second, and the checks' counts per mode."""
    ratios = []
    for stem, r in rows:
        if r["sampled"].get("plan_s") and r["continuous"].get("plan_s"):
            ratios.append((r["continuous"]["plan_s"] / r["sampled"]["plan_s"], stem))
    print(f"## {name}: {len(rows)} files, load {os.getloadavg()[0]:.1f}")
    if ratios:
        v = [x for x, _ in ratios]
        worst = max(ratios)
        print(f"#   plan time continuous / sampled: median {statistics.median(v):.2f}x, mean {statistics.mean(v):.2f}x, "
              f"max {worst[0]:.2f}x ({worst[1]}); over 1.5x: "
              + (", ".join(f"{s} {x:.2f}x" for x, s in sorted(ratios, reverse=True) if x > 1.5) or "none"))
        tot_c = sum(r["continuous"]["plan_s"] for _, r in rows if r["continuous"].get("plan_s"))
        tot_s = sum(r["sampled"]["plan_s"] for _, r in rows if r["sampled"].get("plan_s"))
        print(f"#   total plan time: continuous {tot_c:.1f} s, sampled {tot_s:.1f} s ({tot_c / max(tot_s, 1e-9):.2f}x)")
    for t in ("sampled", "continuous"):
        mine = [r[t] for _, r in rows]
        rates = [r["states_per_s"] for r in mine if r.get("states")]
        safe = [r for r in mine if r.get("dense") is not None]
        print(f"#   {t:10s}: states/s median {statistics.median(rates) if rates else 0:.0f}; plans with a trajectory "
              f"{len(safe)}, valid_solution {sum(1 for r in mine if r.get('valid'))}, dense20 clean "
              f"{sum(1 for r in safe if r['dense'] == 0)}/{len(safe)}, OBB-sum flagged "
              f"{sum(1 for r in mine if r.get('checks', {}).get('continuous collision') == 'fail')}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--shared", default=str(Path(__file__).resolve().parents[1] / ".." / "shared"))
    ap.add_argument("--only", default=None)
    ap.add_argument("--perturb", type=int, default=0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--fresh-only", action="store_true", help="only the perturbed copies (with --perturb)")
    args = ap.parse_args()
    warnings.filterwarnings("ignore")
    files = _files(Path(args.shared), args.only)
    print(f"# {platform.node()} {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}; {len(files)} files")
    rng = np.random.default_rng(args.seed)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        if args.perturb:
            fresh = [_perturbed(f, work, rng) for f in files for _ in range(args.perturb)]
            files = fresh if args.fresh_only else files + fresh
        fresh_set = set(fresh) if args.perturb else set()
        if files:  # compiled kernels load on first use: one unmeasured plan per mode first
            (work / "warm-up").mkdir()
            for t in ("sampled", "continuous"):
                run(files[0], t, work / "warm-up")
            print(f"# warmed up on {files[0].stem}; load {os.getloadavg()[0]:.1f}", flush=True)
        done: dict[str, list] = {"shared": [], "perturbed": []}
        for f in files:
            rows = {t: run(f, t, work) for t in ("sampled", "continuous")}
            load = os.getloadavg()[0]
            for t, r in rows.items():
                cont = r.get("checks", {}).get("continuous collision", "-")
                ratio = (f"{rows['continuous']['plan_s'] / rows['sampled']['plan_s']:5.2f}x"
                         if t == "continuous" and rows["sampled"].get("plan_s") and r.get("plan_s") else "      ")
                print(f"{f.stem[:34]:34s} {t:10s} {r['verdict']:24s} plan {r.get('plan_s', 0):7.2f} s {ratio} "
                      f"states {r.get('states', 0):8d} ({r.get('states_per_s', 0):9.0f}/s) "
                      f"valid {str(r.get('valid')):5s} obb-sum {cont:5s} dense20 {r.get('dense')} "
                      f"{r.get('dense_first', '')} load {load:.1f}", flush=True)
                for step, what, least in r.get("obb_flags", []):
                    print(f"    obb-sum flag: interval [{step}, {step + 1}] with {what}; least distance over 100 "
                          f"interpolated sub-steps {least:.3f} m", flush=True)
            done["perturbed" if f in fresh_set else "shared"].append((f.stem, rows))
        for name, rows in done.items():
            if rows:
                summary(name, rows)
        print(f"# load at the end {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
