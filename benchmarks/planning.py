"""Full CommonRoad planning problems: the receding-horizon safe planner vs commonroad-reactive-planner.

For every shared scenario (``paper/`` and ``dev/``; the *first* planning problem of each file) both planners
run in this process on the same file; success means ``valid_solution`` of commonroad-drivability-checker
accepts the solution (collision, road boundary by its triangulation, kinematic feasibility, goal, start
state), judged against a PlanningProblemSet holding only that planning problem.  Printed per scenario:
success, planning time (reading the file to the solution; validation not included), path length (m) and
duration (s) of the trajectory, and the reason on failure.  The reactive planner needs the ``bench`` extra.

Limits: ours plans with ``plan``'s default options and its 300 s wall-clock limit (``--time-limit``) times the
1-minute load average per core at the file's start (at least 1), so that other processes on the machine do not
decide the outcome; the peer gets ``--peer-time-limit`` CPU seconds of its own process per file
(``--variant-peer-time-limit`` per variant).

Variants (``--variants N``, default 100; 0: none): after the shared files, planning problems generated in code
on the same maps (``benchmarks/variants.py``): *witness* variants start further along our valid trajectory of the
base file with every obstacle driven 0.85-1.15 times as fast -- a valid solution is known to exist when the rest
of that trajectory passes ``valid_solution`` on the variant; *free* variants move the start 0-2 m along its heading,
scale its speed and the obstacles' speeds by 0.85-1.15 -- a valid solution is known to exist only when ours or the
peer's passes.  The figure is: valid / variants where a valid solution is known to exist.

Soundness: every plan of ours that the planner calls safe (``goal_reached``, ``safe_goal_unreachable``) is judged by
the checker's collision and road-boundary checks; the number refuted is printed (the acceptance is zero).

With ``--cli`` it instead times ``commonupproad plan FILE --no-gif --no-plots`` end to end per file (a fresh
process: interpreter start, imports, numba cache loading, planning, writing the files and the drivability
checker's validation), and prints the verdict and validation that ``report.json`` records.

Usage: python benchmarks/planning.py [--shared ../shared] [--only NAME] [--no-peer] [--validate-timeout S]
       [--variants N] [--seed S] [--cli]
"""
from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
import warnings
from pathlib import Path
from typing import Optional

import numpy as np


def _valid(scenario_path: Path, pid: int, solution, timeout: float) -> tuple[bool, str]:
    """valid_solution on the file's scenario and only planning problem ``pid`` (in a child, time-limited)."""
    from commonroad.planning.planning_problem import PlanningProblemSet
    from commonroad_dc.feasibility.solution_checker import valid_solution

    from commonupproad.commonroad.validation import _in_child
    from commonupproad.scenario.loader import read_scenario

    from commonupproad.commonroad.validation import boundary_construction_loops

    scenario, problems = read_scenario(scenario_path)
    loop = boundary_construction_loops(scenario.lanelet_network)
    if loop is not None:
        return False, (f"valid_solution cannot finish: its road-boundary construction circles between lanelets "
                       f"{loop[0]} and {loop[1]} (inconsistent adjacency in the map)")
    only = PlanningProblemSet([problems.planning_problem_dict[pid]])
    try:
        ok = _in_child(lambda: valid_solution(scenario, only, solution)[0], timeout)
    except TimeoutError:
        return False, f"valid_solution did not finish within {timeout:g} s"
    except Exception as exc:  # noqa: BLE001 - the checker signals failures by exceptions
        return False, (f"valid_solution: {type(exc).__name__}; failing checks: "
                       + _failing_checks(scenario, only, solution, timeout))
    return bool(ok), "" if ok else "valid_solution returned False: " + _failing_checks(scenario, only, solution,
                                                                                     timeout)


def _failing_checks(scenario, problems, solution, timeout: float) -> str:
    """Which of valid_solution's own checks fail (each run on its own, in a child)."""
    from commonroad_dc.feasibility import solution_checker as sc

    from commonupproad.commonroad.validation import _in_child

    checks = {"solved_all_problems": lambda: sc.solved_all_problems(problems, solution),
              "goal_reached": lambda: sc.goal_reached(scenario, problems, solution),
              "starts_at_correct_state": lambda: sc.starts_at_correct_state(solution, problems),
              "obstacle_collision": lambda: not sc.obstacle_collision(scenario, problems, solution),
              "boundary_collision": lambda: not sc.boundary_collision(scenario, problems, solution),
              "solution_feasible": lambda: all(r[0] for r in sc.solution_feasible(solution, scenario.dt,
                                                                                   problems).values())}
    bad = []
    for name, fn in checks.items():
        try:
            ok = _in_child(fn, timeout)
        except Exception as exc:  # noqa: BLE001 - the checker signals failures by exceptions
            ok, name = False, f"{name} ({type(exc).__name__})"
        if not ok:
            bad.append(name)
    return ", ".join(bad) or "no single check fails"


def _path_length(xy: np.ndarray) -> float:
    return float(np.hypot(*np.diff(xy, axis=0).T).sum()) if len(xy) > 1 else 0.0


def _refuted(scenario_path: Path, pid: int, solution, timeout: float) -> Optional[str]:
    """Which of the checker's collision and road-boundary checks refute a solution (None: neither)."""
    from commonroad.planning.planning_problem import PlanningProblemSet
    from commonroad_dc.feasibility import solution_checker as sc

    from commonupproad.commonroad.validation import _in_child, boundary_construction_loops
    from commonupproad.scenario.loader import read_scenario

    scenario, problems = read_scenario(scenario_path)
    only = PlanningProblemSet([problems.planning_problem_dict[pid]])
    bad = []
    checks = [("obstacle_collision", lambda: not sc.obstacle_collision(scenario, only, solution))]
    if boundary_construction_loops(scenario.lanelet_network) is None:
        checks.append(("boundary_collision", lambda: not sc.boundary_collision(scenario, only, solution)))
    for name, fn in checks:
        try:
            ok = _in_child(fn, timeout)
        except TimeoutError:
            continue  # the checker did not answer: not refuted, not confirmed
        except Exception as exc:  # noqa: BLE001 - the checker signals failures by exceptions
            ok, name = False, f"{name} ({type(exc).__name__})"
        if not ok:
            bad.append(name)
    return ", ".join(bad) or None


def load_scale() -> float:
    """How many times slower a CPU-bound process runs now than on an idle machine: the 1-minute load average
    per core, at least 1."""
    return max(1.0, os.getloadavg()[0] / (os.cpu_count() or 1))


def run_ours(path: Path, timeout: float, time_limit: float = 300.0) -> dict:
    """Our planner as ``commonupproad plan FILE`` plans: the same planner (``auto``) and the same options
    (:func:`commonupproad.planning.plan_options`: continuous time, the strict rear-end rule, ...), judged by the
    checker; ``trajectory`` is kept.  Its wall-clock limit is ``time_limit`` s times :func:`load_scale` at the
    start, so that the machine's load does not decide the outcome."""
    from commonupproad.commonroad.files import make_solution
    from commonupproad.engine.explore import Limits
    from commonupproad.engine.planner import make_planner
    from commonupproad.engine.verdict import Verdict
    from commonupproad.planning import PLAN_STATE_BUDGET, plan_options
    from commonupproad.scenario import load_task

    limit = time_limit * load_scale()
    t = time.perf_counter()
    task = load_task(path)
    options, ropts = plan_options(time_limit=limit)
    result = make_planner("auto", options, Limits(max_states=PLAN_STATE_BUDGET, time_limit=limit), ropts).plan(task)
    seconds = time.perf_counter() - t
    stages = result.record.get("stages", [])
    out = {"seconds": seconds, "limit": limit, "verdict": str(result.verdict), "time": options.time,
           "stages": len(stages), "fallbacks": result.record.get("fallbacks", 0), "pid": task.ego.planning_problem_id,
           "how": "; ".join([n for n in result.notes if "reached the goal" in n or "manoeuvre" in n][:2]
                            + ([f"steering escalated in {k} stage(s)"] if (k := sum(
                                st["steering_level"] == 1 or st["horizon"] > result.horizon for st in stages)) else [])
                            + ([f"richer action set in {m} braking stage(s)"] if (m := sum(
                                st["steering_level"] == 2 for st in stages)) else []))}
    traj = result.trajectory
    if traj is None or len(traj) < 2:
        out.update(success=False, reason=f"{result.verdict}: " + ("; ".join(result.notes[-1:]) or "no trajectory"))
        return out
    out["length"] = _path_length(traj.states[:, :2])
    out["duration"] = (len(traj) - 1) * task.dt
    out["trajectory"] = traj
    solution = make_solution(task, traj)
    claimed_safe = Verdict(result.verdict).safe
    if traj.goal_time_step is None:
        out.update(success=False, reason=f"{result.verdict}: " + ("; ".join(result.notes[-1:]) or ""))
        if claimed_safe:
            out["refuted"] = _refuted(path, task.ego.planning_problem_id, solution, timeout)
        return out
    ok, why = _valid(path, task.ego.planning_problem_id, solution, timeout)
    out.update(success=ok and claimed_safe, reason=why if claimed_safe else f"{result.verdict} (not claimed safe)")
    if claimed_safe and not ok:
        out["refuted"] = ", ".join(c for c in ("obstacle_collision", "boundary_collision") if c in why) or None
    return out


def run_peer(path: Path, timeout: float, max_steps: int = 400, time_limit: float = 30.0) -> dict:
    """commonroad-reactive-planner's own replanning loop (its default configuration) on the same file, through
    the one driver of ``commonupproad.critical.planners.reactive`` (its trajectory starts with the initial state),
    judged as a KS trajectory of the BMW 320i (CommonRoad vehicle type 2), the vehicle it plans for."""
    try:
        import commonroad_rp  # noqa: F401
    except ImportError as exc:
        return {"skipped": f"commonroad-reactive-planner not installed ({exc.name}); pip install -e '.[bench]'"}
    from commonupproad.critical.planners import NoTrajectory, reactive, solution_of
    from commonupproad.scenario.loader import read_scenario

    t = time.perf_counter()
    try:
        scenario, problems = read_scenario(path)
        pp = next(iter(problems.planning_problem_dict.values()))
        traj = reactive(scenario, pp, max_steps=max_steps, time_limit=time_limit)
    except NoTrajectory as exc:
        return {"seconds": time.perf_counter() - t, "success": False, "reason": str(exc)}
    except Exception as exc:  # noqa: BLE001 - the peer's failures are reported, not raised
        return {"seconds": time.perf_counter() - t, "success": False,
                "reason": f"{type(exc).__name__}: {str(exc).strip()[:80]}"}
    seconds = time.perf_counter() - t
    xy = np.array([s.position for s in traj.state_list])
    out = {"seconds": seconds, "length": _path_length(xy), "duration": (len(traj.state_list) - 1) * scenario.dt}
    ok, why = _valid(path, pp.planning_problem_id, solution_of(scenario, pp, traj), timeout)
    out.update(success=ok, reason=why)
    return out


def run_peer_isolated(path: Path, timeout: float, time_limit: float, grace: float = 30.0) -> dict:
    """:func:`run_peer` in a forked child (``time_limit`` CPU seconds), killed when it has not answered after
    ``time_limit`` times :func:`load_scale` (twice, at least) + ``timeout`` + ``grace`` s of wall time."""
    import multiprocessing as mp

    ctx = mp.get_context("fork")
    parent, child = ctx.Pipe(duplex=False)

    def target():
        try:
            child.send(run_peer(path, timeout, time_limit=time_limit))
        finally:
            child.close()
            import os

            os._exit(0)

    t = time.perf_counter()
    proc = ctx.Process(target=target, daemon=False)  # the child forks valid_solution's own child
    proc.start()
    wall = 2.0 * time_limit * load_scale() + timeout + grace
    got = parent.recv() if parent.poll(wall) else None
    proc.join(1.0)
    if proc.is_alive():
        proc.kill()
    if got is None:
        return {"seconds": time.perf_counter() - t, "success": False,
                "reason": f"killed: no result within {wall:g} s (a single plan() call did not return)"}
    return got


def run_cli(path: Path) -> dict:
    """Wall time of ``commonupproad plan PATH --no-gif --no-plots`` in a fresh process, and its report."""
    import json
    import shutil
    import subprocess
    import sys
    import tempfile

    out = Path(tempfile.mkdtemp(prefix="cup-bench-"))
    exe = shutil.which("commonupproad")
    cmd = [exe] if exe else [sys.executable, "-m", "commonupproad.cli"]
    t = time.perf_counter()
    proc = subprocess.run(cmd + ["plan", str(path), "--out", str(out / "run"), "--no-gif", "--no-plots"],
                          capture_output=True, text=True)
    wall = time.perf_counter() - t
    row = {"wall": wall, "exit": proc.returncode}
    try:
        report = json.loads((out / "run" / "report.json").read_text())
        row.update(verdict=report.get("verdict"), valid=(report.get("validation") or {}).get("valid"),
                   seconds=report.get("seconds", {}))
    except (OSError, ValueError):
        row.update(verdict=None, valid=None, error=(proc.stderr.strip().splitlines() or [""])[-1][:100])
    shutil.rmtree(out, ignore_errors=True)
    return row


def main_cli(files: list[Path]) -> None:
    print(f"machine: {platform.machine()}, python {platform.python_version()}; "
          "`commonupproad plan FILE --no-gif --no-plots`, wall time of a fresh process")
    print(f"{'scenario':36s} | wall s | exit | verdict               | valid | plan s | validation s")
    walls = []
    for f in files:
        r = run_cli(f)
        walls.append(r["wall"])
        sec = r.get("seconds") or {}
        plan_s = sum(sec.get(k, 0.0) for k in ("load", "single", "route", "receding", "search", "synthesis"))
        print(f"{f.stem:36s} | {r['wall']:6.2f} | {r['exit']:4d} | {str(r.get('verdict')):21s} | "
              f"{str(r.get('valid')):5s} | {plan_s:6.2f} | {sec.get('validation', 0.0):6.2f}"
              + (f"  {r['error']}" if r.get("error") else ""), flush=True)
    print(f"end to end: median {statistics.median(walls):.2f} s, max {max(walls):.2f} s over {len(walls)} files")


def _fmt(r: dict) -> str:
    if "skipped" in r:
        return "skipped"
    ok = "yes" if r.get("success") else "no"
    length = f"{r['length']:7.1f}" if "length" in r else "      -"
    dur = f"{r['duration']:5.1f}" if "duration" in r else "    -"
    return f"{ok:3s} {r['seconds']:6.2f} {length} {dur}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shared", default=str(Path(__file__).resolve().parents[2] / "shared"))
    ap.add_argument("--only", default=None, help="substring of the scenario names to run")
    ap.add_argument("--no-peer", action="store_true", help="skip commonroad-reactive-planner")
    ap.add_argument("--no-ours", action="store_true", help="skip the receding-horizon planner")
    ap.add_argument("--validate-timeout", type=float, default=900.0,
                    help="valid_solution time limit for our solutions (s): on a loaded machine the checker needs "
                         "minutes for DEU_Hhr's 180 s trajectory")
    ap.add_argument("--peer-time-limit", type=float, default=20.0, help="CPU seconds per scenario for the peer")
    ap.add_argument("--peer-validate-timeout", type=float, default=30.0,
                    help="valid_solution time limit for the peer's solutions (s); its run is killed after "
                         "peer-time-limit + this + 30 s")
    ap.add_argument("--cli", action="store_true", help="time `commonupproad plan` end to end instead")
    ap.add_argument("--variants", type=int, default=100, help="generated planning problems (0: none)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--jobs", type=int, default=1, help="files planned at a time, each in its own process")
    ap.add_argument("--base-no-peer", action="store_true", help="skip the peer on the shared files (variants only)")
    ap.add_argument("--variant-peer-time-limit", type=float, default=10.0, help="CPU seconds per variant, peer")
    from commonupproad.planning import PLAN_TIME_LIMIT

    ap.add_argument("--time-limit", type=float, default=PLAN_TIME_LIMIT,
                    help="our wall-clock limit per file (s; plan's default), times the load per core at its start")
    ap.add_argument("--variant-dir", default=None, help="where to write the variants (default: a temp dir)")
    args = ap.parse_args()
    files = sorted(Path(args.shared).glob("scenarios/*/*.xml"))
    if args.only:
        files = [f for f in files if args.only in f.name]
    if not files:
        raise SystemExit(f"no scenarios under {args.shared}/scenarios")
    if args.cli:
        main_cli(files)
        return
    warnings.simplefilter("ignore")
    print(f"machine: {platform.machine()} ({platform.processor() or 'cpu'}), python {platform.python_version()}, "
          f"{os.cpu_count()} cores, load average {' '.join(f'{x:.1f}' for x in os.getloadavg())}; "
          "first planning problem of each file; times exclude validation")
    from commonupproad.planning import plan_options

    print(f"ours: the options of `commonupproad plan FILE` ({plan_options()[0].time} time, planner auto)")
    head = "success   s     path m dur s"
    print(f"{'scenario':36s} | ours: {head} | reactive planner: {head}")
    no_peer = args.no_peer
    args.no_peer = no_peer or args.base_no_peer
    ours_rows, peer_rows = _run_files(files, args, args.peer_time_limit, 30.0)
    args.no_peer = no_peer
    _summary("shared", ours_rows, peer_rows)
    if args.variants > 0:
        _run_variant_set(files, ours_rows, args)
    print(f"load average at the end: {' '.join(f'{x:.1f}' for x in os.getloadavg())}")


def _one(f: Path, args, peer_limit: float, grace: float):
    ours = {"skipped": "--no-ours"} if args.no_ours else run_ours(f, args.validate_timeout, args.time_limit)
    peer = {"skipped": "--no-peer"} if args.no_peer else run_peer_isolated(f, args.peer_validate_timeout,
                                                                            peer_limit, grace)
    return ours, peer


def _run_files(files, args, peer_limit: float, grace: float, kinds=None):
    """Ours and the peer on every file (``--jobs`` files at a time, each in its own process); rows in order."""
    ours_rows: list = [None] * len(files)
    peer_rows: list = [None] * len(files)
    if args.jobs > 1:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(args.jobs, mp_context=mp.get_context("fork")) as pool:
            futures = {pool.submit(_one, f, args, peer_limit, grace): i for i, f in enumerate(files)}
            for fut in as_completed(futures):
                i = futures[fut]
                ours_rows[i], peer_rows[i] = fut.result()
                _print_row(files[i], ours_rows[i], peer_rows[i], kinds[i] if kinds else None)
        return ours_rows, peer_rows
    for i, f in enumerate(files):
        ours_rows[i], peer_rows[i] = _one(f, args, peer_limit, grace)
        _print_row(f, ours_rows[i], peer_rows[i], kinds[i] if kinds else None)
    return ours_rows, peer_rows


def _print_row(f: Path, ours: dict, peer: dict, kind) -> None:
    tag = f" [{kind}]" if kind else ""
    print(f"{(f.stem + tag)[:36]:36s} | {_fmt(ours):32s} | {_fmt(peer)}", flush=True)
    if "skipped" not in ours and not ours.get("success"):
        print(f"{'':36s}   ours: {ours.get('reason', '')[:160]}")
    elif ours.get("how"):
        print(f"{'':36s}   ours: {ours['how'][:160]}")
    if ours.get("refuted"):
        print(f"{'':36s}   ours: SAFE CLAIM REFUTED by the checker: {ours['refuted']}")
    if "skipped" not in peer and not peer.get("success"):
        print(f"{'':36s}   peer: {peer.get('reason', '')[:160]}", flush=True)


def _summary(label: str, ours_rows, peer_rows, exists=None) -> None:
    for name, rows in (("ours", ours_rows), ("reactive planner", peer_rows)):
        done = [r for r in rows if "skipped" not in r]
        if not done:
            print(f"{label} {name}: skipped ({rows[0]['skipped'] if rows else '-'})")
            continue
        solved = sum(1 for r in done if r.get("success"))
        line = (f"{label} {name}: {solved}/{len(done)} valid (valid_solution), median time "
                f"{statistics.median(r['seconds'] for r in done):.2f} s, max {max(r['seconds'] for r in done):.2f} s")
        if exists is not None:
            known = [r for r, e in zip(rows, exists) if e and "skipped" not in r]
            line += (f"; {sum(1 for r in known if r.get('success'))}/{len(known)} of those where a valid solution "
                     "is known to exist")
        print(line)
    claimed = [r for r in ours_rows if "skipped" not in r and r.get("verdict") in ("goal_reached",
                                                                                      "safe_goal_unreachable")
               and "trajectory" in r]
    refuted = [r for r in claimed if r.get("refuted")]
    print(f"{label} ours: {len(claimed)} plans called safe, {len(refuted)} refuted by the checker's collision or "
          "road-boundary check")


def _run_variant_set(files, ours_rows, args) -> None:
    import tempfile

    from variants import make_variants, witness_solution

    out_dir = Path(args.variant_dir or tempfile.mkdtemp(prefix="cup-variants-"))
    bases = [(f, r) for f, r in zip(files, ours_rows) if "skipped" not in r]
    solved = [(f, r) for f, r in bases if r.get("success")]
    if not solved:
        print("variants: no base file solved; none generated")
        return
    per = max(1, -(-args.variants // len(solved)))  # ceil
    n_witness = (per + 1) // 2
    variants = []
    for i, (f, r) in enumerate(solved):
        variants += make_variants(f, r["pid"], r.get("trajectory"), out_dir, n_witness, per - n_witness,
                                  args.seed + i)
    variants = variants[: max(args.variants, len(solved))]
    print(f"\nvariants: {len(variants)} planning problems on the maps of the {len(solved)} shared files ours solved "
          f"({n_witness} witness + {per - n_witness} free each; written to {out_dir})")
    exists_w = []
    for v in variants:
        if v.kind == "witness":
            ok, _ = _valid(v.path, _pid(v.path), witness_solution(v), args.validate_timeout)
            exists_w.append(ok)
        else:
            exists_w.append(False)
    print(f"witness variants whose witness passes valid_solution: {sum(exists_w)}/"
          f"{sum(v.kind == 'witness' for v in variants)}")
    ours, peer = _run_files([v.path for v in variants], args, args.variant_peer_time_limit, 10.0,
                            kinds=[f"{v.kind} {v.params}" for v in variants])
    exists = [w or o.get("success", False) or p.get("success", False) for w, o, p in zip(exists_w, ours, peer)]
    print(f"variants where a valid solution is known to exist: {sum(exists)}/{len(variants)} "
          f"(witness {sum(exists_w)}, found by a planner {sum(exists) - sum(exists_w)})")
    _summary("variants", ours, peer, exists)
    for kind in ("witness", "free"):
        idx = [i for i, v in enumerate(variants) if v.kind == kind]
        if idx:
            _summary(f"variants/{kind}", [ours[i] for i in idx], [peer[i] for i in idx], [exists[i] for i in idx])


def _pid(path: Path) -> int:
    from commonupproad.scenario.loader import read_scenario

    return next(iter(read_scenario(path)[1].planning_problem_dict))


if __name__ == "__main__":
    main()
