"""UPPAAL strategies: load, predict throughput, QTree -> DecisionTree conversion and sizes.

Per shared strategy file (``../shared/strategies/*_qt_strategy.json``):

* ``load_ms``: ``QTree.load`` (parse, validate, flatten);
* ``qt_Mobs_s`` / ``dt_Mobs_s``: batched ``predict`` throughput (million
  observations per second, one thread) of the QTree and the minimised
  DecisionTree on ``--samples`` observations; ``qt_single_us``: one
  ``predict`` call on a single observation;
* ``convert_s``, ``minimize_s``, ``compact_s``: ``to_decision_tree()``,
  ``minimized()``, ``compacted()``;
* node counts (splits + leaves): the Q-trees, the raw DecisionTree, minimised, compacted.

Numba compilation (or loading its on-disk cache) is done first on a tiny input
and reported as ``warmup_s``.  Timed runs are the best of ``--repeat``.

Usage: python benchmarks/strategy.py [--samples 200000] [--repeat 3] [--dir ../shared/strategies]
"""
from __future__ import annotations

import os

os.environ.setdefault("NUMBA_NUM_THREADS", "1")  # before numba is imported

import argparse  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from commonupproad.strategy import QTree  # noqa: E402

DEFAULT_DIR = Path(__file__).resolve().parents[1].parent / "shared" / "strategies"


def best_of(repeat: int, fn):
    best, out = float("inf"), None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def observations(qt: QTree, n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    s = len(qt.statevars)
    low, high = qt.bounds()
    low = np.where(np.isfinite(low), low, -1.0)[s:]
    high = np.where(np.isfinite(high), high, 1.0)[s:]
    pad = 0.1 * (high - low) + 1.0
    points = rng.uniform(low - pad, high + pad, size=(n, len(low)))
    if not s:
        return points
    keys = np.array(qt.keys, dtype=float)
    return np.hstack([keys[rng.integers(0, len(keys), size=n)], points])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=200_000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--dir", type=Path, default=DEFAULT_DIR)
    args = parser.parse_args()
    files = sorted(args.dir.glob("*_qt_strategy.json"))
    if not files:
        raise SystemExit(f"no *_qt_strategy.json in {args.dir}")
    print(f"python {platform.python_version()}, numpy {np.__version__}, {platform.machine()}, "
          f"samples={args.samples}, repeat={args.repeat}")

    t = time.perf_counter()
    warm = QTree.load(files[0])
    x = observations(warm, 4)
    warm.predict(x)
    warm.predict(x[0])
    tree = warm.to_decision_tree()
    tree.minimized().compacted().predict(x)
    print(f"warmup_s={time.perf_counter() - t:.2f}")

    header = ("file", "load_ms", "qt_Mobs_s", "qt_single_us", "dt_Mobs_s", "convert_s", "minimize_s", "compact_s",
              "qt_nodes", "dt_nodes", "min_nodes", "compact_nodes", "min_depth")
    rows = []
    for path in files:
        load_s, qt = best_of(args.repeat, lambda: QTree.load(path))
        x = observations(qt, args.samples)
        qt_s, expected = best_of(args.repeat, lambda: qt.predict(x)[0])
        single_s, _ = best_of(args.repeat, lambda: [qt.predict(row) for row in x[:1000]])
        convert_s, raw = best_of(args.repeat, qt.to_decision_tree)
        minimize_s, small = best_of(args.repeat, raw.minimized)
        compact_s, compact = best_of(args.repeat, small.compacted)
        dt_s, got = best_of(args.repeat, lambda: small.predict(x)[0])
        assert np.array_equal(got, expected) and np.array_equal(compact.predict(x)[0], expected)
        rows.append((path.name.replace("_qt_strategy.json", ""), f"{1e3 * load_s:.1f}",
                     f"{len(x) / qt_s / 1e6:.2f}", f"{1e6 * single_s / 1000:.1f}", f"{len(x) / dt_s / 1e6:.2f}",
                     f"{convert_s:.3f}", f"{minimize_s:.3f}", f"{compact_s:.3f}", str(qt.size), str(raw.size),
                     str(small.size), str(compact.size), str(small.depth)))
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    for row in [header, *rows]:
        print("  ".join(cell.rjust(w) for cell, w in zip(row, widths)))


if __name__ == "__main__":
    main()
