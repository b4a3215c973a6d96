"""Throughput of the vehicle-model kernels (unicycle, KS, PM) on one thread.

One *period evaluation* is one (state, action) pair advanced by one period of
``--samples`` samples (all intermediate samples produced); one *sample
evaluation* is one (state, action) pair advanced by one ``dt``.  ``compile_s`` is
the first call on a tiny input (numba compilation, or loading numba's on-disk
cache when it is warm: see the cache hits/misses), measured before the timed runs;
numba's one-off start-up is printed first as ``numba_init_s``.  Timed runs are the
best of ``--repeat``.

Usage: python benchmarks/kernels.py [--states 20000] [--actions 9] [--samples 5] [--dt 0.1] [--substeps 4]
"""
from __future__ import annotations

import os

os.environ.setdefault("NUMBA_NUM_THREADS", "1")  # before numba is imported

import argparse  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402

import numba  # noqa: E402
import numpy as np  # noqa: E402
from numba import njit  # noqa: E402

from commonupproad.dynamics.ks import DEFAULT_SUBSTEPS, ks_bounds, ks_successors  # noqa: E402
from commonupproad.dynamics.params import ks_input_box, official_parameters  # noqa: E402
from commonupproad.dynamics.pm import pm_successors  # noqa: E402
from commonupproad.dynamics.unicycle import unicycle_flow, unicycle_substep_successors  # noqa: E402


@njit(cache=True)
def unicycle_batched(states, accelerations, yaw_rates, dt, n):
    """unicycle_substep_successors for every state: (N, A, n, 4)."""
    ns = states.shape[0]
    na = accelerations.shape[0]
    out = np.empty((ns, na, n, 4))
    for i in range(ns):
        for k in range(na):
            for j in range(n):
                x1, y1, th1, v1 = unicycle_flow(states[i, 0], states[i, 1], states[i, 2], states[i, 3],
                                                accelerations[k], yaw_rates[k], (j + 1) * dt)
                out[i, k, j, 0] = x1
                out[i, k, j, 1] = y1
                out[i, k, j, 2] = th1
                out[i, k, j, 3] = v1
    return out


@njit(cache=True)
def _noop(x):
    return x + 1.0


def unicycle_python_loop(states, accelerations, yaw_rates, dt, n):
    """unicycle_substep_successors called once per state from Python."""
    return [unicycle_substep_successors(s, accelerations, yaw_rates, dt, n) for s in states]


def _cache_info(*dispatchers) -> str:
    hits = sum(sum(d.stats.cache_hits.values()) for d in dispatchers if hasattr(d, "stats"))
    misses = sum(sum(d.stats.cache_misses.values()) for d in dispatchers if hasattr(d, "stats"))
    return f"cache hits {hits}, misses {misses}"


def _time(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def _report(name: str, compile_s: float, seconds: float, pairs: int, samples: int, substeps: int | None,
            cache: str) -> None:
    line = (f"{name:34s} compile_s {compile_s:7.3f}  run_s {seconds:7.4f}  periods/s {pairs / seconds:11.3e}"
            f"  samples/s {pairs * samples / seconds:11.3e}")
    if substeps is not None:
        line += f"  rk4_substeps/s {pairs * samples * substeps / seconds:11.3e}"
    print(line + f"  [{cache}]")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--states", type=int, default=20_000)
    ap.add_argument("--actions", type=int, default=9, help="a 3 x 3 grid when 9, else random")
    ap.add_argument("--samples", type=int, default=5)
    ap.add_argument("--dt", type=float, default=0.1)
    ap.add_argument("--substeps", type=int, default=DEFAULT_SUBSTEPS, help="KS RK4 substeps per dt")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    numba.set_num_threads(1)

    print(f"machine: {platform.processor() or platform.machine()}, os.cpu_count() {os.cpu_count()}, "
          f"python {platform.python_version()}, numba {numba.__version__}, threads used 1")
    n, na, ns, dt = args.states, args.actions, args.samples, args.dt
    print(f"{n} states x {na} actions, {ns} samples of dt = {dt} s per period")
    rng = np.random.default_rng(0)
    raw = official_parameters(2)
    bounds = ks_bounds(raw)
    (r_lo, r_hi), (a_lo, a_hi) = ks_input_box(raw)
    if na == 9:
        g1, g2 = np.meshgrid([r_lo, 0.0, r_hi], [a_lo, 0.0, a_hi], indexing="ij")
        ks_inputs = np.column_stack([g1.ravel(), g2.ravel()])
    else:
        ks_inputs = np.column_stack([rng.uniform(r_lo, r_hi, na), rng.uniform(a_lo, a_hi, na)])
    pos = rng.uniform(-100.0, 100.0, (n, 2))
    heading = rng.uniform(-np.pi, np.pi, n)
    speed = rng.uniform(0.0, 30.0, n)
    ks_states = np.column_stack([pos, rng.uniform(-0.5, 0.5, n), speed, heading])
    uni_states = np.column_stack([pos, heading, speed])
    uni_acc = ks_inputs[:, 1].copy()
    uni_yaw = ks_inputs[:, 0].copy()  # any yaw rates; values do not change the cost
    pm_states = np.column_stack([pos, speed * np.cos(heading), speed * np.sin(heading)])
    ang = rng.uniform(-np.pi, np.pi, na)
    pm_inputs = np.column_stack([a_hi * np.cos(ang), a_hi * np.sin(ang)])
    pm_inputs[0] = 0.0

    t = time.perf_counter()
    _noop(1.0)
    print(f"numba_init_s {time.perf_counter() - t:.3f} (first jitted call: runtime start-up, not in compile_s below)")

    # ---- unicycle (closed form)
    t = time.perf_counter()
    unicycle_batched(uni_states[:2], uni_acc, uni_yaw, dt, ns)
    unicycle_substep_successors(uni_states[0], uni_acc, uni_yaw, dt, ns)
    c = time.perf_counter() - t
    s = _time(lambda: unicycle_batched(uni_states, uni_acc, uni_yaw, dt, ns), args.repeat)
    _report("unicycle batched (njit loop)", c, s, n * na, ns, None,
            _cache_info(unicycle_batched, unicycle_substep_successors, unicycle_flow))
    s = _time(lambda: unicycle_python_loop(uni_states, uni_acc, uni_yaw, dt, ns), 1)
    _report("unicycle_substep_successors (py)", 0.0, s, n * na, ns, None, "per-state Python loop")

    # ---- KS (RK4)
    t = time.perf_counter()
    ks_successors(ks_states[:2], ks_inputs, dt, ns, 1, bounds)
    c = time.perf_counter() - t
    for sub in sorted({1, args.substeps}):
        s = _time(lambda: ks_successors(ks_states, ks_inputs, dt, ns, sub, bounds), args.repeat)
        _report(f"ks_successors substeps={sub}", c if sub == 1 else 0.0, s, n * na, ns, sub,
                _cache_info(ks_successors))

    # ---- PM (closed form)
    t = time.perf_counter()
    pm_successors(pm_states[:2], pm_inputs, dt, ns)
    c = time.perf_counter() - t
    s = _time(lambda: pm_successors(pm_states, pm_inputs, dt, ns), args.repeat)
    _report("pm_successors", c, s, n * na, ns, None, _cache_info(pm_successors))


if __name__ == "__main__":
    main()
