"""The UPPAAL network verifier on the paper's generated models, next to UPPAAL's own log.

    python benchmarks/uppaal_verify.py [--models DIR] [--only NAME,...] [--no-minE] [--no-native] [--kernels-now]
                                       [--perturb SEED] [--json OUT]

For each model: build time, the three queries of query_exp1.q (E[], control: A[], minE under safe) with
verdict, states and CPU time, explored states per second, and UPPAAL's verdict, stored states and CPU
time from result_exp1.log.  UPPAAL's times were measured by the paper's authors on an M2 MacBook Pro
(UPPAAL 5.1): a different machine, so only the ratio's order of magnitude means something.  Report
the load of this machine with the figures (`uptime`).

The model's functions run as numba kernels where they qualify (stateless ones, and those naming state
variables that are aggregates of int and bool leaves) once their generated Python has cost a CPU
budget (``commonupproad.uppaal.evaluate.native``); the kernels' machine code is cached on disk, so a
model's first run on a machine ("cold") pays numba's compilation and later runs ("warm") load it
while the network is built.  The build line says which kernels were warm and which ran;
``--no-native`` runs the generated Python only.  ``--perturb SEED`` runs copies of the models whose
obstacle trajectories are moved by up to 3 % (``perturbed_paper_model`` of the tests, written to a
temporary directory; nobody tuned them): UPPAAL's columns are then those of the original models.
"""
from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

from commonupproad.uppaal.verify import Verifier, build_network, read_queries
from commonupproad.uppaal.verifyta import parse_output

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "uppaal" / "paper-exp1"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--models", type=Path, default=SHARED)
    ap.add_argument("--only", default="")
    ap.add_argument("--no-minE", action="store_true", help="skip the third query (minE)")
    ap.add_argument("--no-native", action="store_true", help="no numba kernels: generated Python only")
    ap.add_argument("--kernels-now", action="store_true",
                    help="kernels from the first call (uppaal verify --kernels now): compiled if not cached")
    ap.add_argument("--perturb", type=int, default=None, metavar="SEED",
                    help="copies of the models with obstacle trajectories moved by up to 3 %%")
    ap.add_argument("--json", type=Path, default=None)
    a = ap.parse_args()
    tmp = None
    if a.perturb is not None:
        import sys
        import tempfile

        sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "uppaal"))
        from model_text import perturbed_paper_model

        tmp = tempfile.TemporaryDirectory()
        for f in a.models.iterdir():
            text = f.read_text()
            if f.name.endswith("_generated_lanelet.xml"):
                text = perturbed_paper_model(text, a.perturb)
            (Path(tmp.name) / f.name).write_text(text)
        a.models = Path(tmp.name)
        print(f"perturbed copies (seed {a.perturb}); UPPAAL's columns are the original models'")
    log = {r.scenario: r for r in parse_output((a.models / "result_exp1.log").read_text())}
    only = {s for s in a.only.split(",") if s}
    rows = []
    print(f"load: {os.getloadavg()[0]:.1f} (1-min average) on {os.cpu_count()} cores")
    print("| model | query | ours | states | CPU ms | states/s | UPPAAL | UPPAAL states | UPPAAL CPU ms | load |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, run in log.items():
        path = next(iter(a.models.glob(f"{name}*_generated_lanelet.xml")), None)
        if path is None or (only and name not in only):
            continue
        qs = read_queries(a.models / "query_exp1.q")
        if a.no_minE:
            qs = qs[:2]
        c0 = time.process_time()
        v = Verifier(path, network=build_network(path, native=not a.no_native,
                                                 native_budget=0 if a.kernels_now else None))
        build = time.process_time() - c0
        k = v.net.kernels
        kernels = "no kernels" if k is None or not k.wrappers else (
            f"kernels {','.join(sorted(k.wrappers))}; machine code cached (warm): {','.join(k.cached) or 'none'}")
        results = v.run(qs)
        for r, vq, uf in zip(results, qs, run.formulas):
            cpu = v.cpu.get(vq.index, r.time_s)
            rate = r.states / cpu if cpu > 0 else float("nan")
            row = {"model": name, "query": vq.index, "verdict": r.verdict, "states": r.states,
                   "cpu_ms": round(cpu * 1000), "states_per_s": round(rate), "build_ms": round(build * 1000),
                   "uppaal_verdict": uf.verdict, "uppaal_states": uf.states_stored, "uppaal_cpu_ms": uf.cpu_ms,
                   "value": r.value, "notes": list(r.notes), "kernels": kernels,
                   "load": round(os.getloadavg()[0], 1)}
            rows.append(row)
            print(f"| {name} | {vq.index} | {r.verdict} | {r.states} | {row['cpu_ms']} | {row['states_per_s']} | "
                  f"{uf.verdict} | {uf.states_stored or '-'} | {uf.cpu_ms} | {row['load']} |", flush=True)
        used = [py for py, w in (k.wrappers.items() if k is not None else ()) if w.mode[0] == 1]
        print(f"|   (build {build * 1000:.0f} ms; {kernels}; used: {','.join(used) or 'none'}) "
              f"| | | | | | | | | |", flush=True)
    if a.json:
        a.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
