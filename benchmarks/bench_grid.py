"""Meshed networks: an r x r grid of RC cells with one algebraic loop over the whole grid.

The grid of ``tests/_rc_grid.py`` (r^2 states, ~6 r^2 bonds, every node effort
fixed by the resistive mesh): load, then the state-space matrices as floats,
two ways in the same run:

* **symbolic**: ``derive_state_space`` (exact elimination over the parameter
  symbols) then ``to_numpy`` -- the reference path, tried while it stays under
  ``--budget`` seconds (a size over budget is skipped with the larger ones);
* **numeric**: ``bondgraph.numeric.derive_numeric`` (causal equations in floats,
  one sparse LU), checked equal to the symbolic matrices where both ran.

CPU seconds of this process; each size in a fresh child process (no cache
filled by a smaller size).

Run::

    python benchmarks/bench_grid.py [--sizes 2,3,4,5,10,20,30] [--budget 60]
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_CHILD = """
import json, sys, time, resource
sys.path.insert(0, {root!r}); sys.path.insert(0, {tests!r})
import numpy as np
import bondgraph as bg
from bondgraph.numeric import derive_numeric
from _rc_grid import rc_grid
bg.loads(rc_grid(1)); derive_numeric(bg.loads(rc_grid(1))); bg.derive_state_space(bg.loads(rc_grid(1))).to_numpy()
text = rc_grid({r})
out = {{}}
t = time.process_time(); model = bg.loads(text); out["load"] = time.process_time() - t
t = time.process_time(); num = derive_numeric(model); out["numeric"] = time.process_time() - t
out["states"] = num.A.shape[0]; out["bonds"] = len(model.bonds)
if {symbolic}:
    t = time.process_time(); ss = bg.derive_state_space(model); out["derive"] = time.process_time() - t
    t = time.process_time(); M = ss.to_numpy(); out["to_numpy"] = time.process_time() - t
    out["diff"] = max(float(np.abs(a - b).max(initial=0.0) / max(np.abs(b).max(initial=0.0), 1e-300))
                      for a, b in zip(num.to_numpy(), M))
print(json.dumps(out))
"""


def run_size(r: int, symbolic: bool, budget: float) -> dict | None:
    code = _CHILD.format(root=str(ROOT), tests=str(ROOT / "tests"), r=r, symbolic=symbolic)
    try:
        p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           timeout=4 * budget)
    except subprocess.TimeoutExpired:
        return None
    if p.returncode != 0:
        print(p.stderr[-2000:], file=sys.stderr)
        return None
    return json.loads(p.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="2,3,4,5,10,20,30")
    ap.add_argument("--budget", type=float, default=60.0,
                    help="skip the symbolic path at sizes after one slower than this (s)")
    args = ap.parse_args(argv)
    sizes = [int(s) for s in args.sizes.split(",")]
    print("| r | states | bonds | load s | numeric derive s | load + numeric s | symbolic derive s "
          "| + to_numpy s | symbolic / numeric | max rel diff |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    symbolic, ok, last, timed_out = True, True, {}, None
    for r in sizes:
        res = run_size(r, symbolic, args.budget)
        if res is None and symbolic:  # the symbolic path timed out: numeric alone
            symbolic, timed_out = False, r
            res = run_size(r, False, args.budget)
        if res is None:
            print(f"| {r} | | | failed | | | | | | |")
            ok = False
            continue
        last[r] = res
        total_num = res["load"] + res["numeric"]
        if "derive" in res:
            sym = res["derive"] + res["to_numpy"]
            ratio = f"{sym / res['numeric']:,.0f}x"
            cols = f"{res['derive']:.3f} | {res['to_numpy']:.3f} | {ratio} | {res['diff']:.1e}"
            ok = ok and res["diff"] <= 1e-9
            if sym > args.budget:
                symbolic = False
        elif r == timed_out:
            cols = f"> {4 * args.budget:.0f} s (stopped) | | |"
        else:
            cols = "not tried | | |"
        print(f"  r = {r}: {res}", file=sys.stderr)
        print(f"| {r} | {res['states']} | {res['bonds']} | {res['load']:.3f} | {res['numeric']:.3f} "
              f"| {total_num:.3f} | {cols} |")
    print()
    for r, bound in ((10, 0.5), (30, 5.0)):
        if r in last:
            t = last[r]["numeric"] + last[r].get("to_numpy_numeric", 0.0)
            print(f"target r = {r}: numeric derive (to_numpy included) {t:.3f} s CPU "
                  f"(bound {bound} s): {'met' if t < bound else 'NOT met'}; with loading "
                  f"{t + last[r]['load']:.3f} s")
    if 10 in last and "derive" in last[10]:
        t = last[10]["derive"]
        print(f"target symbolic derivation r = 10 < 5 s: {t:.1f} s, {'met' if t < 5 else 'NOT met'}")
    else:
        print(f"target symbolic derivation r = 10 < 5 s: NOT met (stopped after "
              f"{4 * args.budget:.0f} s CPU at r = {timed_out})")
    print("numeric = symbolic to 1e-9 where both ran:", "ok" if ok else "FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
