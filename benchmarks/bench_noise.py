"""hybond's own methods in noise: where issue 11's speed target (>= 1 M samples/s) stands.

Same-run ratios, CPU time of this process (``time.process_time``), one BLAS
thread:

1. **The rewind method in noise** (``hybond diagnose`` on each bundled
   ``*_noise`` scenario: learnt thresholds, parity, contradiction and carried
   tests): its rewind run, with the parity test's bias estimates computed
   once per record and mode (:meth:`diagnosis.isolation.ParityTest.record_estimates`,
   the default) against the per-chunk reference (``isolation.WHOLE_RECORD =
   False``), alternating, best of ``--repeat``; decisions compared (exit
   status 1 when they differ). Then the same scenario without its noise
   (same plant, inputs and faults), timed the same way in the same run: the
   issue's "same-run ratio to noise-free". ``--scale K`` makes every record
   ``K`` times longer (the scenarios are 10^3-10^4 samples, where a run's
   fixed costs weigh; ``--scale 100`` gives the paper's 10^6 samples).

2. **The robust method** (:class:`diagnosis.robust.RobustDiagnoser`, the
   campaigns' ``method: robust``) on each bundled ``*_noise`` scenario's
   plant with 5 % tolerances: one record with the scenario's noise and a
   sensor bias on the first output from mid-record, twice the minimal
   detectable size the method reports (the isolation runs), one
   fault-free noisy record, and the same plant's noise-free record (the
   issue's "same-run ratio to noise-free"); compiled kernels against the numpy
   path (``compiled.use_kernels(False)``), decisions compared.

Run::

    python benchmarks/bench_noise.py [--scenarios paper_noise,...] [--repeat 3] [--only rewind|robust]
                                     [--scale K]
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

__all__ = ["rewind_case", "robust_case", "main"]

SCENARIOS = ["paper_noise", "two_tanks_noise", "drivetrain_noise", "buck_noise", "starter_noise"]


def _decisions(r):
    return (r.switches, r.isolated, [str(d) for d in r.discrete_faults],
            list(map(str, r.mode_estimate)), np.asarray(r.alarms).tolist())


def rewind_case(names, repeat: int, scale: float = 1.0) -> bool:
    """The rewind run of each noisy scenario: whole-record parity estimates vs per chunk."""
    import diagnosis.isolation as iso
    from rewind_capture import captured_rewind

    print("## The rewind method in noise: the parity test's estimates per record vs per chunk\n")
    print("| scenario | samples | switches | per chunk (CPU) | per record (CPU) | samples/s | ratio "
          "| decisions | noise-free (CPU) | noise-free samples/s | in noise / noise-free |")
    print("|---|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|")
    ok = True
    for name in names:
        orig, args, kwargs = captured_rewind(name, scale=scale)
        n = args[1].size
        cpu: dict = {True: [], False: []}
        out = {}
        try:
            for _ in range(max(1, repeat)):
                for whole in (False, True):
                    iso.WHOLE_RECORD = whole
                    c0 = time.process_time()
                    out[whole] = orig(*args, **kwargs)
                    cpu[whole].append(time.process_time() - c0)
        finally:
            iso.WHOLE_RECORD = True
        same = _decisions(out[True]) == _decisions(out[False])
        ok &= same
        a, b = min(cpu[False]), min(cpu[True])
        orig0, args0, kwargs0 = captured_rewind(name, noise_free=True, scale=scale)
        c_free = np.inf
        for _ in range(max(1, repeat)):
            c0 = time.process_time()
            orig0(*args0, **kwargs0)
            c_free = min(c_free, time.process_time() - c0)
        n0 = args0[1].size
        print(f"| {name} | {n} | {len(out[True].switches)} | {1e3 * a:.0f} ms | {1e3 * b:.0f} ms "
              f"| {n / b:,.0f} | {a / b:.2f} | {'identical' if same else 'DIFFERENT'} "
              f"| {1e3 * c_free:.0f} ms | {n0 / c_free:,.0f} | {(n / b) / (n0 / c_free):.2f} |",
              flush=True)
    print()
    return ok


def robust_case(names, repeat: int) -> bool:
    """The robust method in noise (faulty and fault-free) and without noise, kernels vs numpy."""
    import bondgraph
    from bondgraph import compiled
    from bondgraph.faults import SensorBias
    from bondgraph.scenario import load_scenario
    from diagnosis.robust import RobustDiagnoser

    print("## The robust method: in noise against noise-free, compiled kernels against the "
          "numpy path\n")
    print("| scenario | samples | record | diagnosed | kernels (CPU) | samples/s | numpy path (CPU) "
          "| ratio | decisions | ratio to noise-free (kernels) |")
    print("|---|---:|---|---|---:|---:|---:|---:|---|---:|")
    for name in names:
        sc = load_scenario(ROOT / "models" / "scenarios" / f"{name}.yaml")
        m = sc.model
        ss = {md: bondgraph.derive_state_space(m, md, states=sc.states) for md in m.modes}
        D = RobustDiagnoser(ss, m.automaton, noise=sc.noise, tolerance=0.05,
                            parameters=sc.parameters or None)
        sim = dict(x0=sc.x0, mode0=sc.mode0, inputs=sc.inputs or None,
                   parameters=sc.parameters or None)
        o = m.outputs[0]
        quiet = bondgraph.simulate(m, sc.t_end, sc.dt, noise=sc.noise, seed=3, **sim)
        # twice the minimal detectable bias the method reports for that sensor
        sizes = D.minimal_detectable(D.run(quiet.t, quiet.u_nominal, quiet.y_measured))
        bias = 2.0 * float(sizes[f"sensor:{o}"])
        recs = {
            "noise + bias": bondgraph.simulate(m, sc.t_end, sc.dt, noise=sc.noise, seed=3,
                                               faults=[SensorBias(o, 0.5 * sc.t_end, offset=bias)],
                                               **sim),
            "noise": quiet,
            "noise-free": bondgraph.simulate(m, sc.t_end, sc.dt, **sim),
        }
        res, cps = {}, {}
        for label, tr in recs.items():
            ym = tr.y_measured if label != "noise-free" else tr.y
            for flag in (True, False):
                with compiled.use_kernels(flag):
                    D.run(tr.t, tr.u_nominal, ym)            # warm: filters, compilation
                    best = np.inf
                    for _ in range(max(1, repeat)):
                        c0 = time.process_time()
                        res[label, flag] = D.run(tr.t, tr.u_nominal, ym)
                        best = min(best, time.process_time() - c0)
                cps[label, flag] = tr.t.size / best
        for label, tr in recs.items():
            a, b = res[label, True], res[label, False]
            same = (a.diagnosed == b.diagnosed and a.isolated == b.isolated and np.array_equal(a.alarms, b.alarms)
                    and list(map(str, a.mode_estimate)) == list(map(str, b.mode_estimate)))
            k, npy = cps[label, True], cps[label, False]
            print(f"| {name} | {tr.t.size} | {label} | {a.diagnosed or '-'} "
                  f"| {1e3 * tr.t.size / k:.0f} ms | {k:,.0f} "
                  f"| {1e3 * tr.t.size / npy:.0f} ms | {k / npy:.2f} "
                  f"| {'identical' if same else 'different'} "
                  f"| {k / cps['noise-free', True]:.2f} |", flush=True)
    print()
    return True


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--only", choices=["rewind", "robust"], default=None)
    ap.add_argument("--scale", type=float, default=1.0,
                    help="rewind records this many times longer (t_end scaled)")
    a = ap.parse_args(argv)
    ok = True
    if a.only in (None, "rewind"):
        ok &= rewind_case(a.scenarios.split(","), a.repeat, a.scale)
    if a.only in (None, "robust"):
        ok &= robust_case(a.scenarios.split(","), a.repeat)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
