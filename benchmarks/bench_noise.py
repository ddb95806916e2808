"""hybond's own methods in noise: where issue 11's speed target (>= 1 M samples/s) stands.

Same-run ratios, CPU time of this process (``time.process_time``), one BLAS
thread:

1. **The rewind method in noise** (``hybond diagnose`` on each bundled
   ``*_noise`` scenario: learnt thresholds, parity, contradiction and carried
   tests): its rewind run, with the parity test's bias estimates computed
   once per record and mode (:meth:`diagnosis.isolation.ParityTest.record_estimates`,
   the default) against the per-chunk reference (``isolation.WHOLE_RECORD =
   False``), alternating, best of ``--repeat``; decisions compared (exit
   status 1 when they differ).

Run::

    python benchmarks/bench_noise.py [--scenarios paper_noise,...] [--repeat 3]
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

__all__ = ["rewind_case", "main"]

SCENARIOS = ["paper_noise", "two_tanks_noise", "drivetrain_noise", "buck_noise", "starter_noise"]


def _decisions(r):
    return (r.switches, r.isolated, [str(d) for d in r.discrete_faults],
            list(map(str, r.mode_estimate)), np.asarray(r.alarms).tolist())


def rewind_case(names, repeat: int) -> bool:
    """The rewind run of each noisy scenario: whole-record parity estimates vs per chunk."""
    import diagnosis
    import diagnosis.isolation as iso
    import diagnosis.offline as offline
    from bondgraph.scenario import load_scenario

    print("## The rewind method in noise: the parity test's estimates per record vs per chunk\n")
    print("| scenario | samples | switches | per chunk (CPU) | per record (CPU) | samples/s | ratio "
          "| decisions |")
    print("|---|---:|---:|---:|---:|---:|---:|---|")
    ok = True
    orig = offline.run_rewind
    for name in names:
        got = []

        def grab(*args, **kwargs):
            got.append((args, kwargs))
            return orig(*args, **kwargs)

        offline.run_rewind = grab
        try:
            diagnosis.diagnose_scenario(load_scenario(ROOT / "models" / "scenarios" / f"{name}.yaml"))
        finally:
            offline.run_rewind = orig
        args, kwargs = got[-1]                 # the diagnosis run (the others learn)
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
        print(f"| {name} | {n} | {len(out[True].switches)} | {1e3 * a:.0f} ms | {1e3 * b:.0f} ms "
              f"| {n / b:,.0f} | {a / b:.2f} | {'identical' if same else 'DIFFERENT'} |", flush=True)
    print()
    return ok


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args(argv)
    ok = rewind_case(a.scenarios.split(","), a.repeat)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
