"""Per-class table of a robust campaign store (issue 11's figures).

    python benchmarks/robust_classes.py DIR [DIR ...] [--diagnoser robust] [--runs]

Reads ``DIR/results.sqlite`` of ``hybond campaign`` and prints, per system and
overall: false alarms, alarms before onset, missed at or above the minimal
detectable size, isolation (first named for isolable classes; right group for
the others; also over the runs at or above the minimal detectable size:
``iso_first>=det``, per class ``right>=det``), mode right (pooled, on fault-free
runs, and over the samples in a declared configuration: a stuck switch can put the plant in one no declared
mode has; per class also the share of samples in such a configuration), size within 10 % (bias
and component runs >= 2x the minimal size), CPU samples/s; then per fault class
(kind + target) the same counts, so the classes that dominate the misses show.
``--runs``: list the missed / mis-isolated runs (run, label, size ratio, named).
"""
from __future__ import annotations

import argparse
import json
import sqlite3
import sys
from pathlib import Path


def load(d: Path, diagnoser: str):
    import pandas as pd

    con = sqlite3.connect(d / "results.sqlite")
    runs = pd.read_sql("select * from runs", con)
    res = pd.read_sql("select * from results", con)
    con.close()
    res = res[res["diagnoser"] == diagnoser]
    return runs.merge(res, on="run", suffixes=("", "_r"))


def _cls(r) -> str:
    if not r["label"] or r["label"] != r["label"]:
        return "none"
    k = r["kind"]
    lab = r["label"]
    if lab.startswith("switch:"):
        return f"{lab}/stuck-{r['state']}"
    return f"{lab}/{k}"


def headline(df) -> dict:
    import numpy as np

    ff = df[~df["faulty"].astype(bool)]
    fy = df[df["faulty"].astype(bool)]
    ratio = fy["size_ratio"].astype(float)
    above = (ratio >= 1.0) | ratio.isna()
    iso = fy[fy["isolable"].astype(bool)]
    oth = fy[~fy["isolable"].astype(bool)]
    big = fy["kind"].isin(["bias", "component"]) & fy["true_size"].notna() & (ratio >= 2.0)
    err = fy["estimate_error"].astype(float)
    cpu = df["cpu_seconds"].sum()
    return {
        "runs": len(df), "fault_free": len(ff),
        "FA": f"{int(ff['false_positive'].sum())}/{len(ff)}",
        "early": f"{int(fy['alarm_before_onset'].sum())}/{len(fy)}",
        "missed>=det": f"{int(fy.loc[above, 'missed'].sum())}/{int(above.sum())}",
        "iso_first": f"{int(iso['isolated_first'].sum())}/{len(iso)}",
        # the same over the runs at or above the class's minimal detectable size: a fault
        # below it cannot be expected to be detected, let alone isolated
        "iso_first>=det": (f"{int(iso.loc[above[iso.index], 'isolated_first'].sum())}"
                           f"/{int(above[iso.index].sum())}"),
        "group_other": f"{int(oth['isolated_group'].sum())}/{len(oth)}",
        "mode": f"{100 * df['mode_accuracy'].mean():.2f}%",
        "mode_ff": f"{100 * ff['mode_accuracy'].mean():.2f}%" if len(ff) else "-",
        # over the samples in a declared configuration (stores before session 9: "-")
        "mode_decl": (f"{100 * df['mode_accuracy_declared'].astype(float).mean():.2f}%"
                      if "mode_accuracy_declared" in df else "-"),
        "size10": f"{int((err[big] <= 0.1).sum())}/{int(big.sum())}",
        "ksps": f"{df['samples'].sum() / cpu / 1e3:.0f}" if cpu > 0 else "-",
    }


def per_class(df):
    rows = []
    fy = df[df["faulty"].astype(bool)].copy()
    fy["cls"] = fy.apply(_cls, axis=1)
    for c, g in fy.groupby("cls"):
        ratio = g["size_ratio"].astype(float)
        above = (ratio >= 1.0) | ratio.isna()
        right = g["isolated_first"].where(g["isolable"].astype(bool), g["isolated_group"])
        dec = (100 * g["mode_accuracy_declared"].astype(float).mean(),
               100 * g["undeclared_fraction"].astype(float).mean()) \
            if "mode_accuracy_declared" in g else (float("nan"), float("nan"))
        rows.append((c, len(g), int(g.loc[above, "missed"].sum()), int(above.sum()),
                     int(right.astype(bool).sum()), bool(g["isolable"].astype(bool).all()),
                     int(right[above].astype(bool).sum()),
                     100 * g["mode_accuracy"].mean(), int(g["alarm_before_onset"].sum())) + dec)
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dirs", nargs="+", type=Path)
    ap.add_argument("--diagnoser", default="robust")
    ap.add_argument("--runs", action="store_true", help="list missed / mis-isolated runs")
    a = ap.parse_args(argv)
    for d in a.dirs:
        df = load(d, a.diagnoser)
        h = headline(df)
        print(f"== {d.name}: " + "  ".join(f"{k} {v}" for k, v in h.items()))
        print(f"   {'class':34s} runs  missed>=det  right  (isolable) right>=det mode%  early"
              f"  mode%decl undecl%")
        for c, n, mi, ab, ok, isol, okab, mode, early, mdec, und in per_class(df):
            print(f"   {c:34s} {n:4d}  {mi:3d}/{ab:<4d}     {ok:3d}/{n:<3d} {'iso' if isol else 'grp'}"
                  f"       {okab:3d}/{ab:<4d}  {mode:6.2f} {early:3d}     {mdec:6.2f}  {und:5.1f}")
        if a.runs:
            fy = df[df["faulty"].astype(bool)]
            for _, r in fy.iterrows():
                right = r["isolated_first"] if r["isolable"] else r["isolated_group"]
                if r["missed"] or not right or r["mode_accuracy"] < 0.97:
                    named = json.loads(r["named"]) if r["named"] else []
                    print(f"     run {int(r['run']):4d} {_cls(r):30s} ratio {r['size_ratio']!s:6.6} "
                          f"onset {r['onset']!s:6.6} missed {int(r['missed'])} mode "
                          f"{r['mode_accuracy']:.3f} named {named[:3]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
