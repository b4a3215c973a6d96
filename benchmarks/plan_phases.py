"""The whole `commonupproad` command as a user runs it: start-up, warm and first-run `plan --demo`, real scenarios.

One command, each figure from fresh processes, printed as one table at the end:
* `commonupproad --help` and `--version` (wall seconds, best of 3);
* `plan --demo` with a warm numba cache (after one priming run): wall and CPU seconds of each run, the minimum
  (the figure least inflated by other work on a shared machine) and the median, and the phase times of the
  fastest run's report.json;
* `plan --demo` with an empty numba cache (NUMBA_CACHE_DIR pointing at a fresh directory): the first run of a
  fresh install, how much longer than the warm run it takes, and whether the "compiling kernels" line was shown;
* with `--variants N`: `plan` with the demo's game on N variants of the demo generated in code (start moved along
  its heading, its speed and every obstacle's speed scaled; benchmarks/variants.py, seeded), files nobody tuned
  the demo for: wall and CPU seconds each and their median;
* the default `plan` (no options but --out) on the shared CommonRoad scenarios (`../shared/scenarios`, the
  24 files of `paper/` and `dev/`, or the first N with `--scenarios N`): wall per file, verdict, whether the
  drivability checker's validation in the run accepted the solution, and the median.

Usage: python benchmarks/plan_phases.py [--demo-name overtake] [--runs 3] [--no-cold] [--variants N] [--scenarios N|all|0]
                                        [--shared ../shared] [--timeout 600] [-- extra plan options]
The load average is printed before and after: on a shared machine wall times are inflated; CPU seconds are
the steadier figure.  With PYTHONDONTWRITEBYTECODE set, Python would compile the package's sources in every
run (an installed package has its bytecode cached), so the package is byte-compiled first (compileall).  Targets (quiet 2-core VM): --help/--version <= 0.5 s, warm demo <= 5 s, first run
<= 20 s over the warm one, median default plan on the scenarios <= 5 s.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _run(args, env=None, timeout=None) -> tuple[float, float, subprocess.CompletedProcess]:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(args, capture_output=True, text=True, env=env, timeout=timeout)
    except subprocess.TimeoutExpired as exc:
        proc = subprocess.CompletedProcess(args, -9, exc.stdout or "", exc.stderr or "")
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, proc


def _load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.1f} (5 min {five:.1f}) on {os.cpu_count()} cores"


def shared_scenarios(shared: Path, count) -> list[Path]:
    files = sorted(shared.glob("scenarios/paper/*.xml")) + sorted(shared.glob("scenarios/dev/*.xml"))
    return files if count == "all" else files[: int(count)]


def demo_game_flags(name: str) -> list[str]:
    """The command-line options that give a scenario file the demo's game (its preset and tuning)."""
    from commonupproad.scenario.demos import DEMOS

    game = dict(DEMOS[name].game)
    flags = ["--preset", game.pop("preset", "default")]
    if "period_steps" in game:
        flags += ["--period-steps", str(game.pop("period_steps"))]
    if "horizon" in game:
        flags += ["--horizon", str(game.pop("horizon"))]
    inputs = game.pop("inputs", None)
    if inputs is not None:  # a full grid of (steering rate, acceleration) or (acceleration, yaw rate)
        first = ",".join(f"{v:g}" for v in sorted({a for a, _ in inputs}))
        second = ",".join(f"{v:g}" for v in sorted({b for _, b in inputs}))
        dyn = "ks" if flags[1] == "default" else "unicycle"
        flags += (["--steering-rates", first, "--accelerations", second] if dyn == "ks"
                  else ["--accelerations", first, "--yaw-rates", second])
    if game:
        raise SystemExit(f"demo {name}: no command-line options for {sorted(game)}")
    return flags


def _variant_row(a, cli, tmp: Path) -> tuple[str, str, str]:
    """Plan with the demo's game on ``a.variants`` free variants of the demo scenario."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from variants import make_variants

    from commonupproad.scenario.demos import DEMOS
    from commonupproad.scenario.loader import read_scenario

    base = DEMOS[a.demo_name].write(tmp / "variant-base")
    _, problems = read_scenario(base)
    pid = min(problems.planning_problem_dict)
    variants = make_variants(base, pid, None, tmp / "variants", 0, a.variants, a.seed)
    flags = demo_game_flags(a.demo_name)
    walls, cpus = [], []
    for v in variants:
        wall, cpu, proc = _run(cli + ["plan", str(v.path), "--out", str(tmp / f"v-{v.path.stem}"), "--json",
                                      *flags, *a.extra], timeout=a.timeout)
        try:
            report = json.loads(proc.stdout)
            verdict, total = report["verdict"], report["seconds"]["total"]
        except (ValueError, KeyError):
            verdict, total = f"exit {proc.returncode}", float("nan")
        walls.append(wall)
        cpus.append(cpu)
        print(f"variant    {wall:6.2f} s wall  {cpu:6.2f} s CPU   {v.path.stem} {v.params}: {verdict}, "
              f"report total {total:.2f} s   {_load()}", flush=True)
    return (f"plan, demo's game, {len(walls)} variants", f"{statistics.median(walls):.2f} s",
            f"median (min {min(walls):.2f} s, max {max(walls):.2f} s; CPU median {statistics.median(cpus):.2f} s)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--demo-name", default="overtake")
    ap.add_argument("--runs", type=int, default=3, help="warm demo runs (the minimum is reported, the median beside it)")
    ap.add_argument("--no-cold", action="store_true", help="skip the empty-cache run")
    ap.add_argument("--scenarios", default="all", help="how many shared scenarios to plan on: all, N or 0")
    ap.add_argument("--variants", type=int, default=0, help="variants of the demo to plan on with its game")
    ap.add_argument("--seed", type=int, default=0, help="seed of the variants")
    ap.add_argument("--shared", default=str(ROOT.parent / "shared"), help="the shared data folder")
    ap.add_argument("--timeout", type=float, default=600.0, help="seconds per scenario run")
    ap.add_argument("extra", nargs="*", help="further plan options (demo runs)")
    a = ap.parse_args()
    cli = [sys.executable, "-m", "commonupproad.cli"]
    rows: list[tuple[str, str, str]] = []  # (what, figure, note)
    print(_load(), flush=True)
    if os.environ.get("PYTHONDONTWRITEBYTECODE"):
        import commonupproad
        import compileall

        compileall.compile_dir(str(Path(commonupproad.__file__).parent), quiet=1)
        print("PYTHONDONTWRITEBYTECODE is set: byte-compiled the package first, as an installation would be",
              flush=True)
    for flag in ("--help", "--version"):
        walls = [_run(cli + [flag])[0] for _ in range(3)]
        rows.append((f"{flag}", f"{min(walls):.2f} s", "best of 3 (target <= 0.5 s)"))
        print(f"{flag:10s} {min(walls):6.2f} s wall (best of 3)", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        def plan(out: str, env=None):
            wall, cpu, proc = _run(cli + ["plan", "--demo-name", a.demo_name, "--out", str(Path(tmp) / out),
                                          *a.extra], env)
            if proc.returncode not in (0, 1, 3, 4):
                raise SystemExit(f"plan failed ({proc.returncode}): {proc.stderr[-500:]}")
            report = json.loads((Path(tmp) / out / "report.json").read_text())
            return wall, cpu, report, proc.stderr

        plan("prime")  # fills the numba cache
        walls, best = [], None
        for i in range(a.runs):
            wall, cpu, report, _ = plan(f"warm{i}")
            walls.append(wall)
            phases = "  ".join(f"{k} {v:.2f}" for k, v in report["seconds"].items() if k not in ("times",))
            if best is None or wall < best[0]:
                best = (wall, cpu, phases)
            print(f"warm plan  {wall:6.2f} s wall  {cpu:6.2f} s CPU   phases (s): {phases}   {_load()}", flush=True)
        warm = min(walls)
        rows.append((f"warm plan --demo ({a.demo_name})", f"{warm:.2f} s",
                     f"minimum of {a.runs} (median {statistics.median(walls):.2f} s); the fastest run: {best[1]:.2f} s "
                     f"CPU, phases {best[2]} (target <= 5 s)"))
        if not a.no_cold:
            env = dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp) / "numba-cache"))
            wall, cpu, report, err = plan("cold", env)
            shown = "compiling kernels (first run only)" in err
            print(f"first run  {wall:6.2f} s wall  {cpu:6.2f} s CPU   notice shown: {shown}   "
                  f"total {report['seconds']['total']:.2f} s", flush=True)
            rows.append(("first plan --demo (empty numba cache)", f"{wall:.2f} s",
                         f"{wall - warm:+.2f} s over the warm run, {cpu:.1f} s CPU, compile notice shown: {shown}"
                         " (target <= 20 s over warm)"))
        if a.variants:
            rows.append(_variant_row(a, cli, Path(tmp)))
        files = [] if a.scenarios == "0" else shared_scenarios(Path(a.shared), a.scenarios)
        if a.scenarios != "0" and not files:
            print(f"no shared scenarios under {a.shared}/scenarios: skipped", flush=True)
        times, valid = [], 0
        for f in files:
            wall, cpu, proc = _run(cli + ["plan", str(f), "--out", str(Path(tmp) / f"s-{f.stem}"), "--quiet",
                                          "--json"], timeout=a.timeout)
            try:
                report = json.loads(proc.stdout)
                verdict = report["verdict"]
                ok = bool((report.get("validation") or {}).get("valid"))
            except (ValueError, KeyError):
                verdict, ok = f"exit {proc.returncode}" + (" (timeout)" if proc.returncode == -9 else ""), False
            times.append(wall)
            valid += ok
            print(f"scenario   {wall:6.2f} s wall  {cpu:6.2f} s CPU   {f.parent.name}/{f.stem}: {verdict}"
                  f"{', valid' if ok else ''}", flush=True)
        if times:
            rows.append((f"default plan, {len(times)} shared scenarios", f"{statistics.median(times):.2f} s",
                         f"median; min {min(times):.2f} s, max {max(times):.2f} s (target median <= 5 s); "
                         f"{valid} valid by the checker"))
    print(_load())
    print()
    width = max(len(r[0]) for r in rows)
    print(f"{'measure':{width}s}  {'seconds':>9s}  note")
    for what, figure, note in rows:
        print(f"{what:{width}s}  {figure:>9s}  {note}")


if __name__ == "__main__":
    main()
