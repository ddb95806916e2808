"""Loading benchmark: model files to BondGraph, bonds per second, and the issue-13 size targets.

Run::

    python benchmarks/bench_load.py [--sizes 2000,10000] [--repeat 3] [--derive] [--million]

Measures, by CPU time of this process (``time.process_time``; the machine is
shared, so wall time would count the other processes):

* the YAML layer on the N-stage RLC ladder file of the derivation benchmark
  (``bench_derive_hybond.ladder_yaml``: 3 parameters, 5 elements and 5 bonds a
  stage): the fast plain-subset reader (``bondgraph.yaml_fast``, what
  ``parse_yaml`` uses) against the full reader (PyYAML's libyaml composer and
  the located-value converter, ``yamlio._parse_full``: the path every file took
  before, still the path of every file outside the subset) -- same work, same
  result (checked), same run: the ratio is the anchor;
* ``bondgraph.loads`` of the whole file (YAML, model building, validation),
  in bonds per second (issue 13's target: 10^5 bonds/s);
* ``--derive``: load + ``derive_state_space`` of the N = 10^4 ladder (target
  < 5 s);
* ``--million``: ``bench_scap.ladder(10**6)`` built in memory and
  ``assign_causality``, CPU time and peak memory (``ru_maxrss``) of a fresh
  process (target < 10 s and < 1 GB).

Old-code figures come from running the same script from a checkout of the old
commit (``cd old && python /path/to/bench_load.py``: it imports the
``bondgraph`` of the working directory); the ratio of the YAML layer is
printed in every run.
"""
from __future__ import annotations

import argparse
import gc
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from bench_derive_hybond import ladder_yaml  # noqa: E402


def _best(fn, repeat: int) -> float:
    best = math.inf
    for _ in range(repeat):
        gc.collect()
        c0 = time.process_time()
        fn()
        best = min(best, time.process_time() - c0)
    return best


def yaml_and_load(n: int, repeat: int) -> dict:
    """CPU seconds of the two YAML readers and of ``loads`` on the ``n``-stage ladder."""
    import bondgraph
    from bondgraph import yamlio

    text = ladder_yaml(n)
    out: dict = {"N": n}
    bonds = len(bondgraph.loads(text).bonds)
    out["bonds"] = bonds
    fast = getattr(yamlio, "_parse_full", None) is not None
    if fast:
        from bondgraph.yaml_fast import read_plain

        gc.disable()  # as loads() does while it reads
        try:
            out["yaml_full"] = _best(lambda: yamlio._parse_full(text, "ladder.yaml"), repeat)
            out["yaml_fast"] = _best(lambda: read_plain(text, "ladder.yaml"), repeat)
        finally:
            gc.enable()
        out["same"] = _same(read_plain(text, "l.yaml"), yamlio._parse_full(text, "l.yaml")[0])
    out["load"] = _best(lambda: bondgraph.loads(text, file="ladder.yaml"), repeat)
    return out


def _same(a, b) -> bool:
    from bondgraph.yamlio import YamlMap, YamlSeq

    if type(a) is not type(b):
        return False
    if isinstance(a, YamlMap):
        return (list(a) == list(b) and a.location == b.location
                and a.key_locations == b.key_locations
                and a.value_locations == b.value_locations
                and all(_same(a[k], b[k]) for k in a))
    if isinstance(a, YamlSeq):
        return (len(a) == len(b) and a.location == b.location
                and a.item_locations == b.item_locations
                and all(_same(x, y) for x, y in zip(a, b)))
    return a == b


def load_and_derive(n: int) -> dict:
    import bondgraph

    bondgraph.derive_state_space(bondgraph.loads(ladder_yaml(3)))  # imports, as a warm process
    text = ladder_yaml(n)
    c0 = time.process_time()
    model = bondgraph.loads(text)
    c1 = time.process_time()
    bondgraph.derive_state_space(model)
    c2 = time.process_time()
    return {"N": n, "load": c1 - c0, "derive": c2 - c1}


_MILLION = """
import json, resource, sys, time
sys.path.insert(0, {here!r})
import bench_scap
from bondgraph import assign_causality
c0 = time.process_time()
m = bench_scap.ladder({n})
c1 = time.process_time()
r = assign_causality(m)
c2 = time.process_time()
assert len(r.strokes) == len(m.bonds)
print(json.dumps({{"bonds": len(m.bonds), "build": c1 - c0, "scap": c2 - c1,
                  "maxrss_gb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6}}))
"""


def million(n: int = 10 ** 6) -> dict:
    """Build + SCAP of the ``n``-element ladder in a fresh process (its own peak memory)."""
    code = _MILLION.format(here=str(HERE), n=n)
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       cwd=os.getcwd())
    if p.returncode:
        raise RuntimeError(p.stderr[-2000:])
    return json.loads(p.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="2000,10000")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--derive", action="store_true", help="load + derive of N = 10^4")
    ap.add_argument("--million", action="store_true", help="10^6 bonds built + SCAP")
    args = ap.parse_args(argv)
    print(f"load average at start: {os.getloadavg()[0]:.1f} (2-core machine; CPU seconds)")
    print()
    print("| N | bonds | YAML full reader s | YAML fast reader s | full / fast | same result "
          "| loads s | bonds/s | target 1e5 bonds/s |")
    print("|---:|---:|---:|---:|---:|---|---:|---:|---|")
    ok = True
    for n in [int(s) for s in args.sizes.split(",")]:
        r = yaml_and_load(n, args.repeat)
        print(f"  N={n}: {r}", file=sys.stderr)
        rate = r["bonds"] / r["load"]
        if "yaml_fast" in r:
            ok &= r["same"]
            yaml_cols = (f"{r['yaml_full']:.3f} | {r['yaml_fast']:.3f} | "
                         f"{r['yaml_full'] / r['yaml_fast']:.1f}x | {'yes' if r['same'] else 'NO'}")
        else:
            yaml_cols = "- | - | - | -"
        print(f"| {n} | {r['bonds']} | {yaml_cols} | {r['load']:.3f} | {rate:,.0f} | "
              f"{'met' if rate >= 1e5 else 'NOT met'} |")
    if args.derive:
        r = load_and_derive(10 ** 4)
        total = r["load"] + r["derive"]
        print()
        print(f"N = 10^4 ladder: load {r['load']:.2f} s + derive {r['derive']:.2f} s = "
              f"{total:.2f} s CPU (target < 5 s: {'met' if total < 5 else 'NOT met'})")
    if args.million:
        r = million()
        total = r["build"] + r["scap"]
        print()
        print(f"10^6-element ladder ({r['bonds']} bonds): build {r['build']:.2f} s + SCAP "
              f"{r['scap']:.2f} s = {total:.2f} s CPU, peak {r['maxrss_gb']:.2f} GB "
              f"(target < 10 s and < 1 GB: "
              f"{'met' if total < 10 and r['maxrss_gb'] < 1 else 'NOT met'})")
    print()
    print(f"load average at end: {os.getloadavg()[0]:.1f}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
