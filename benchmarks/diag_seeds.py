"""Issue 9's "Done when" over many noise seeds, on every bundled switched system.

For each system of ``tests/_diag_systems.py`` (fault-free scenario, 5-sigma
sensor-bias scenario, biased output) and each seed ``0 .. N-1`` (the
scenario's own seed replaced; thresholds learnt on seed + 1, as ``hybond
diagnose`` does), this runs ``diagnosis.diagnose_scenario`` with default
poles and learnt thresholds (a ``poles:`` / ``thresholds:`` the scenario's
``diagnosis:`` carries is dropped: the acceptance is on the defaults) and
prints, per system:

* fault-free runs with an alarm (sensor or discrete), and which;
* estimated mode = physical mode on the fault-free runs: median and worst
  (seed), and the runs under 99 %;
* the bias runs where the biased output is isolated, and only it, within 10
  observer time constants of the onset (no alarm before it): count, and the
  delay in time constants (median and worst over the isolated runs).

Systems run one after the other in one process (the machine is shared)::

    python benchmarks/diag_seeds.py                       # all five, seeds 0-19
    python benchmarks/diag_seeds.py --systems buck_converter --seeds 10
    python benchmarks/diag_seeds.py --json > seeds.json

Progress (one line per run) goes to stderr. docs/diagnosis.md ("Figures over
many seeds") and docs/models.md ("Acceptance") quote its output.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
import warnings

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, ".."))
sys.path.insert(0, os.path.join(HERE, "..", "tests"))

from _diag_systems import SCEN, SYSTEMS  # noqa: E402
from bondgraph.scenario import load_scenario  # noqa: E402
from diagnosis import diagnose_scenario  # noqa: E402


#: ``diagnosis:`` keys dropped from the scenarios (``--keep-poles``: thresholds only)
DROP = ["poles", "thresholds"]


def defaults_only(sc, seed: int):
    """``sc`` with ``seed`` and without the ``diagnosis:`` keys that would replace a default."""
    diag = {k: v for k, v in (sc.diagnosis or {}).items() if k not in DROP}
    return dataclasses.replace(sc, seed=seed, diagnosis=diag)


def _alarms(res) -> list:
    return ([(round(float(t), 6), n) for t, n in res.isolated]
            + [(round(float(d.time), 6), d.kind) for d in res.discrete_faults])


#: overrides of diagnose_scenario (``--scheme``)
OVERRIDES: dict = {}


def fault_free(sc, seed: int) -> dict:
    c0 = time.process_time()
    run = diagnose_scenario(defaults_only(sc, seed), **OVERRIDES)
    res, tr = run.result, run.trajectory
    return {"seed": seed, "alarms": _alarms(res), "mode": float(res.mode_accuracy(tr.flow_mode)),
            "tau": float(run.info["time_constant"]), "cpu": time.process_time() - c0}


def biased(sc, seed: int, output: str) -> dict:
    c0 = time.process_time()
    run = diagnose_scenario(defaults_only(sc, seed), **OVERRIDES)
    res, tr = run.result, run.trajectory
    start = min(float(f.start) for f in sc.faults)
    tau = float(run.info["time_constant"])
    delay = res.detection_delay(output, start)
    before = [a for a in _alarms(res) if a[0] < start]
    wrong = [(round(float(t), 6), n) for t, n in res.isolated if n != output]
    taus = None if delay is None else float(delay) / tau
    ok = taus is not None and taus <= 10.0 and not before and not wrong
    return {"seed": seed, "delay_taus": taus, "before": before, "wrong": wrong, "ok": ok,
            "mode": float(res.mode_accuracy(tr.flow_mode)), "tau": tau,
            "cpu": time.process_time() - c0}


def summarise(system: str, ff: list[dict], bi: list[dict]) -> dict:
    if not ff:      # --bias-only: the bias runs' mode accuracy stands in
        ff = [dict(r, alarms=r["before"]) for r in bi]
    acc = np.array([r["mode"] for r in ff])
    worst = int(np.argmin(acc))
    iso = [r["delay_taus"] for r in bi if r["ok"]]
    return {
        "system": system, "seeds": len(ff),
        "alarm_runs": [(r["seed"], r["alarms"][:3]) for r in ff if r["alarms"]],
        "mode_median": float(np.median(acc)), "mode_worst": float(acc[worst]),
        "mode_worst_seed": int(ff[worst]["seed"]),
        "mode_below_99": [(r["seed"], round(100 * r["mode"], 2)) for r in ff if r["mode"] < 0.99],
        "bias_ok": len(iso), "bias_runs": len(bi),
        "bias_taus_median": float(np.median(iso)) if iso else None,
        "bias_taus_worst": float(max(iso)) if iso else None,
        "bias_failures": [(r["seed"], r["delay_taus"] if r["delay_taus"] is None
                           else round(r["delay_taus"], 2), r["before"][:2], r["wrong"][:2])
                          for r in bi if not r["ok"]],
        "cpu_s": round(sum(r["cpu"] for r in ff + bi), 1),
    }


def line(s: dict) -> str:
    def pct(x):
        return f"{100 * x:.2f} %"

    bt = ("-" if s["bias_taus_median"] is None else
          f"{s['bias_taus_median']:.2f} / {s['bias_taus_worst']:.2f} tau")
    out = (f"{s['system']:20s} fault-free alarms {len(s['alarm_runs'])}/{s['seeds']}; "
           f"mode median {pct(s['mode_median'])}, worst {pct(s['mode_worst'])} "
           f"(seed {s['mode_worst_seed']}), < 99 %: {len(s['mode_below_99'])}; "
           f"bias isolated right {s['bias_ok']}/{s['bias_runs']} (median/worst {bt})"
           f"  [{s['cpu_s']} s CPU]")
    if s["alarm_runs"]:
        out += f"\n    alarms: {s['alarm_runs']}"
    if s["mode_below_99"]:
        out += f"\n    mode < 99 %: {s['mode_below_99']}"
    if s["bias_failures"]:
        out += f"\n    bias failures (seed, taus, alarms before, wrong outputs): {s['bias_failures']}"
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--systems", default=",".join(SYSTEMS))
    ap.add_argument("--seeds", type=int, default=20, help="seeds 0 .. N-1 (default 20)")
    ap.add_argument("--first", type=int, default=0, help="first seed (default 0)")
    ap.add_argument("--no-bias", action="store_true", help="fault-free runs only")
    ap.add_argument("--bias-only", action="store_true", help="5-sigma bias runs only")
    ap.add_argument("--keep-poles", action="store_true",
                    help="keep the poles a scenario gives (the paper's -70: not the default rule)")
    ap.add_argument("--scheme", choices=("dos", "gos", "auto"), help="observer scheme "
                    "(default: what hybond diagnose uses)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    if args.scheme:
        OVERRIDES["scheme"] = args.scheme
    if args.keep_poles:
        DROP.remove("poles")
    seeds = range(args.first, args.first + args.seeds)
    report = []
    for system in args.systems.split(","):
        ff_name, bias_name, output = SYSTEMS[system]
        sc_ff = load_scenario(SCEN / f"{ff_name}.yaml")
        sc_b = load_scenario(SCEN / f"{bias_name}.yaml")
        ff, bi = [], []
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            for s in seeds:
                if not args.bias_only:
                    ff.append(fault_free(sc_ff, s))
                    r = ff[-1]
                    print(f"[{system} seed {s}] fault-free: mode {100 * r['mode']:.2f} %, "
                          f"alarms {r['alarms'][:3]}", file=sys.stderr, flush=True)
                if not args.no_bias:
                    bi.append(biased(sc_b, s, output))
                    r = bi[-1]
                    print(f"[{system} seed {s}] bias {output}: ok={r['ok']} taus={r['delay_taus']}"
                          f" before={r['before'][:2]} wrong={r['wrong'][:2]}",
                          file=sys.stderr, flush=True)
        s = summarise(system, ff, bi)
        report.append(s)
        if not args.json:
            print(line(s), flush=True)
    if args.json:
        json.dump(report, sys.stdout, indent=1)
        sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
