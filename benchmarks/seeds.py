"""Diagnosis figures over many noise seeds: median and worst, per method.

A figure measured on one seed says little about a noisy scenario (the paper's
``paper_noise.yaml`` gave 98.5 % on its seed 2021 and 55.8 % on seed 1). This
script runs ``diagnosis.diagnose_scenario`` -- exactly what ``hybond
diagnose`` does -- on a scenario for seeds ``0 .. N-1`` (the scenario's own
seed replaced; thresholds learnt on seed + 1 as the CLI does) and prints, per
method, the median and worst of: estimated mode = physical mode, false
isolations (outputs isolated that are not faulty, or before the fault's
start), detection delay of each injected sensor fault.

    python benchmarks/seeds.py models/scenarios/paper_noise.yaml --seeds 20
    python benchmarks/seeds.py models/scenarios/paper_noise.yaml --seeds 20 --json

docs/diagnosis.md and docs/paper-reproduction.md quote its output.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from bondgraph.scenario import load_scenario  # noqa: E402
from diagnosis import diagnose_scenario  # noqa: E402


def one(sc, seed: int, method: str) -> dict:
    run = diagnose_scenario(dataclasses.replace(sc, seed=seed), method=method)
    res, tr = run.result, run.trajectory
    faulty = {getattr(f, "target", None) for f in sc.faults}
    starts = {getattr(f, "target", None): float(f.start) for f in sc.faults}
    false = [(t, n) for t, n in res.isolated if n not in faulty or t < starts.get(n, np.inf)]
    delays = {n: res.detection_delay(n, s) for n, s in starts.items() if n in res.output_names}
    return {"seed": seed, "physical": res.mode_accuracy(tr.flow_mode),
            "commanded": res.mode_accuracy(tr.mode), "false_isolations": len(false),
            "delays": delays}


def summarise(rows: list[dict]) -> dict:
    acc = np.array([r["physical"] for r in rows])
    fa = np.array([r["false_isolations"] for r in rows])
    out = {"runs": len(rows), "mode_physical_median": float(np.median(acc)),
           "mode_physical_worst": float(acc.min()),
           "mode_physical_worst_seed": int(rows[int(np.argmin(acc))]["seed"]),
           "runs_with_false_isolation": int((fa > 0).sum())}
    names = sorted({n for r in rows for n in r["delays"]})
    for n in names:
        d = [r["delays"][n] for r in rows]
        found = [x for x in d if x is not None]
        out[f"delay_{n}"] = {"missed": len(d) - len(found),
                             "median": float(np.median(found)) if found else None,
                             "worst": float(max(found)) if found else None}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario")
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--methods", default="rewind,paper")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    sc = load_scenario(args.scenario)
    report = {"scenario": os.path.basename(args.scenario), "seeds": f"0..{args.seeds - 1}"}
    for method in args.methods.split(","):
        t0 = time.process_time()
        rows = [one(sc, s, method) for s in range(args.seeds)]
        report[method] = summarise(rows) | {"cpu_s": round(time.process_time() - t0, 1)}
    if args.json:
        json.dump(report, sys.stdout, indent=2)
        sys.stdout.write("\n")
        return 0
    print(f"{report['scenario']}, seeds {report['seeds']}")
    for method in args.methods.split(","):
        r = report[method]
        line = (f"  {method:7s} mode = physical: median {100 * r['mode_physical_median']:.2f} %, "
                f"worst {100 * r['mode_physical_worst']:.2f} % (seed {r['mode_physical_worst_seed']}); "
                f"runs with a false isolation {r['runs_with_false_isolation']}/{r['runs']}")
        for k, v in r.items():
            if k.startswith("delay_"):
                line += (f"; {k[6:]}: missed {v['missed']}, delay median "
                         f"{v['median'] if v['median'] is None else round(v['median'], 4)} s, "
                         f"worst {v['worst'] if v['worst'] is None else round(v['worst'], 4)} s")
        print(line + f"  [{r['cpu_s']} s CPU]")
    return 0


if __name__ == "__main__":
    sys.exit(main())
