"""Campaign throughput: a 1000-run Monte Carlo campaign of the paper's system on 2 workers.

The bundled ``models/campaigns/paper.yaml`` (10 s runs at dt = 1 ms: 10,001
samples each; sensor, actuator, component and valve faults; two noise
levels; plant mismatch), ``--runs`` runs (1000), on a process pool of
``--workers`` (2). Target (issue 10): under 10 minutes of wall time.

Printed, all from the same run:

* wall time of the campaign (preparation: nominal runs and learnt
  thresholds, then the runs), runs per second, and the ratio to the
  10-minute target;
* the CPU seconds per run of each part (simulation, each diagnoser, the
  extra ROC reruns), mean and p95, from the store: the anchor of the
  parallel speed-up ``sum(CPU) / wall`` (2.0 is perfect on 2 workers; a
  loaded machine shows it lower);
* the load average before and after (the machine is shared).

``--diagnosers a,b`` keeps only those diagnosers (to time the fastest
correct method alone), ``--no-roc`` drops the ROC reruns.

Run::

    python benchmarks/bench_campaign.py [--runs 1000] [--workers 2] [--diagnosers hybond]
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from diagnosis.campaign import load_campaign, run_campaign  # noqa: E402

TARGET_S = 600.0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--campaign", default=str(ROOT / "models" / "campaigns" / "paper.yaml"))
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--dask", default=None)
    ap.add_argument("--diagnosers", default=None, help="comma-separated subset")
    ap.add_argument("--no-roc", action="store_true")
    ap.add_argument("--out", default=None, help="keep the store here (default: a temp dir)")
    args = ap.parse_args(argv)
    c = load_campaign(args.campaign)
    if args.diagnosers:
        keep = args.diagnosers.split(",")
        c = dataclasses.replace(c, diagnosers=[d for d in c.diagnosers if d.name in keep],
                                text=c.text + f"\n# diagnosers {keep}")
    if args.no_roc:
        c = dataclasses.replace(c, roc_scales=[], text=c.text + "\n# no roc")
    load0 = os.getloadavg()
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="bench_campaign_"))
    t0 = time.monotonic()
    res = run_campaign(c, out, workers=args.workers, dask=args.dask, runs=args.runs,
                       progress=True, report=False)
    wall = time.monotonic() - t0
    load1 = os.getloadavg()
    runs, df = res.runs, res.results
    n = len(runs)
    print(f"campaign {c.name}: {n} runs x {len(c.diagnosers)} diagnosers "
          f"({', '.join(d.name for d in c.diagnosers)}), {int(runs['samples'].iloc[0])} samples per run, "
          f"ROC scales {c.roc_scales or 'none'}, {args.workers} workers"
          + (f", dask {args.dask}" if args.dask else ""))
    print(f"wall {wall:.1f} s (target {TARGET_S:.0f} s: ratio {wall / TARGET_S:.2f}), "
          f"{n / wall:.2f} runs/s; load average {load0[0]:.1f} before, {load1[0]:.1f} after")
    print()
    print("| part | CPU s per run, mean | p95 | total CPU s | runs/s per core |")
    print("|---|---:|---:|---:|---:|")
    total = float(runs["sim_cpu_seconds"].sum())
    rows = [("simulation", runs["sim_cpu_seconds"].to_numpy())]
    for d in c.diagnosers:
        g = df[df["diagnoser"] == d.name]
        rows.append((f"{d.name} ({d.method})", g["cpu_seconds"].to_numpy()))
        if c.roc_scales:
            rows.append((f"{d.name} ROC reruns", g["roc_cpu_seconds"].to_numpy()))
    for name, v in rows:
        print(f"| {name} | {v.mean():.3f} | {np.percentile(v, 95):.3f} | {v.sum():.1f} | "
              f"{1.0 / max(v.mean(), 1e-9):.1f} |")
        total += v.sum() if name != "simulation" else 0.0
    if "run_cpu_seconds" in runs:
        whole = runs["run_cpu_seconds"].to_numpy(dtype=float)
        print(f"| drawing, scoring (rest of a run) | {(whole.sum() - total) / n:.3f} | | "
              f"{whole.sum() - total:.1f} | |")
        total = float(whole.sum())
    print(f"| all | {total / n:.3f} | | {total:.1f} | {n / max(total, 1e-9):.2f} |")
    if runs["noise"].nunique() > 1:
        print()
        print("| diagnoser | " + " | ".join(f"CPU s/run, noise level {lv}" for lv in
                                           sorted(runs["noise"].unique())) + " |")
        print("|---|" + "---:|" * runs["noise"].nunique())
        for d in c.diagnosers:
            g = df[df["diagnoser"] == d.name]
            print(f"| {d.name} | " + " | ".join(
                f"{g[g['noise'] == lv]['cpu_seconds'].mean():.3f}"
                for lv in sorted(runs["noise"].unique())) + " |")
    print()
    print(f"parallel speed-up sum(CPU)/wall = {total / wall:.2f} on {args.workers} workers "
          f"(preparation and the parent's store writes included in wall)")
    print(f"store: {out}/results.sqlite")
    return 0 if n == args.runs else 1


if __name__ == "__main__":
    sys.exit(main())
