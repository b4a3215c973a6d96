"""Load and plan on every shared scenario; prints load time, verdict, states expanded and search time.

Usage: python benchmarks/plan_shared.py [--budget 20000] [--time-limit 30] [--shared ../shared]
"""
from __future__ import annotations

import argparse
import platform
import statistics
import time
from pathlib import Path

from commonupproad.engine import SearchLimits, plan_safe
from commonupproad.game import GameConfig, DFSModel
from commonupproad.scenario import load_task


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--shared", default=str(Path(__file__).resolve().parents[2] / "shared"))
    ap.add_argument("--budget", type=int, default=20_000)
    ap.add_argument("--time-limit", type=float, default=30.0)
    args = ap.parse_args()
    files = sorted(Path(args.shared).glob("scenarios/*/*.xml"))
    if not files:
        raise SystemExit(f"no scenarios under {args.shared}/scenarios")
    print(f"machine: {platform.processor() or platform.machine()}, python {platform.python_version()}")
    print(f"{'scenario':40s} {'load s':>7s} {'H':>3s} {'verdict':26s} {'states':>7s} {'search s':>8s} {'states/s':>9s}")
    loads, searches = [], []
    for f in files:
        t = time.perf_counter()
        task = load_task(f)
        load_s = time.perf_counter() - t
        model = DFSModel(task, GameConfig())
        r = plan_safe(model, SearchLimits(max_states=args.budget, time_limit=args.time_limit))
        rate = r.stats.states_expanded / max(r.stats.seconds, 1e-9)
        loads.append(load_s)
        searches.append(r.stats.seconds)
        print(f"{f.stem:40s} {load_s:7.3f} {model.horizon:3d} {r.verdict:26s} {r.stats.states_expanded:7d}"
              f" {r.stats.seconds:8.2f} {rate:9.0f}")
    print(f"median load {statistics.median(loads):.3f} s, median search {statistics.median(searches):.2f} s")


if __name__ == "__main__":
    main()
