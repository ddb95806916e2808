"""Meshed networks: an r x r grid of RC cells with one algebraic loop over the whole grid.

The grid of ``tests/_rc_grid.py`` (r^2 states, ~6 r^2 bonds, every node effort
fixed by the resistive mesh): load, then the state-space matrices, three ways
in the same run:

* **numeric**: ``bondgraph.numeric.derive_numeric`` (causal equations in
  floats, one sparse LU);
* **symbolic, shared**: ``derive_state_space(model, shared=True)``: the
  grid's loop solved exactly in shared form, entries over named auxiliaries
  (``bondgraph.shared_elimination``), then ``to_numpy``. This is the default
  from r = 3 on (loops of more than ``SHARED_MIN_UNKNOWNS`` = 48 unknowns;
  r = 2 has 44);
* **symbolic, nested** (the reference: what ``derive_state_space`` did before
  the shared form, ``shared=False``), then ``to_numpy``.

Both symbolic paths are checked equal to the numeric matrices (1e-9 relative)
where they ran, and each is tried while the previous size stayed under
``--budget`` seconds (a size over budget is skipped with the larger ones; a
run is stopped after 4 x budget).

CPU seconds of this process (the machine is shared: wall time would measure
the neighbours); each size and path in a fresh child process (no cache filled
by a smaller size).

Run::

    python benchmarks/bench_grid.py [--sizes 2,3,4,5,6,8,10,12,15,20,30] [--budget 60]
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_CHILD = """
import json, sys, time
sys.path.insert(0, {root!r}); sys.path.insert(0, {tests!r})
import numpy as np
import bondgraph as bg
from bondgraph.numeric import derive_numeric
from _rc_grid import rc_grid
warm = bg.loads(rc_grid(1)); derive_numeric(warm)
bg.derive_state_space(warm, shared=True).to_numpy(); bg.derive_state_space(warm, shared=False).to_numpy()
text = rc_grid({r})
out = {{}}
t = time.process_time(); model = bg.loads(text); out["load"] = time.process_time() - t
t = time.process_time(); num = derive_numeric(model); out["numeric"] = time.process_time() - t
out["states"] = num.A.shape[0]; out["bonds"] = len(model.bonds)
path = {path!r}
if path:
    t = time.process_time(); ss = bg.derive_state_space(model, shared=(path == "shared"))
    out["derive"] = time.process_time() - t
    t = time.process_time(); M = ss.to_numpy(); out["to_numpy"] = time.process_time() - t
    out["aux"] = len(ss.aux)
    out["diff"] = max(float(np.abs(a - b).max(initial=0.0) / max(np.abs(b).max(initial=0.0), 1e-300))
                      for a, b in zip(num.to_numpy(), M))
print(json.dumps(out))
"""


def run_size(r: int, path: str, budget: float) -> dict | None:
    """One child process: load + numeric, and the symbolic ``path`` ('shared', 'nested', '')."""
    code = _CHILD.format(root=str(ROOT), tests=str(ROOT / "tests"), r=r, path=path)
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
    ap.add_argument("--sizes", default="2,3,4,5,6,8,10,12,15,20,30")
    ap.add_argument("--budget", type=float, default=60.0,
                    help="skip a symbolic path at sizes after one slower than this (s)")
    args = ap.parse_args(argv)
    sizes = [int(s) for s in args.sizes.split(",")]
    print("| r | states | bonds | load s | numeric derive s | shared derive s | + to_numpy s "
          "| auxiliaries | nested derive s (reference) | + to_numpy s | nested / shared "
          "| max rel diff shared, nested |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    live = {"shared": True, "nested": True}
    stopped: dict[str, int] = {}
    ok, last = True, {}
    sym: dict[str, dict[int, dict]] = {"shared": {}, "nested": {}}
    for r in sizes:
        base = None
        for path in ("shared", "nested"):
            if not live[path]:
                continue
            res = run_size(r, path, args.budget)
            if res is None:
                live[path], stopped[path] = False, r
                continue
            base = base or res
            sym[path][r] = res
            ok = ok and res["diff"] <= 1e-9
            if res["derive"] + res["to_numpy"] > args.budget:
                live[path] = False
        if base is None:
            base = run_size(r, "", args.budget)
        if base is None:
            print(f"| {r} | | | failed | | | | | | | | |")
            ok = False
            continue
        last[r] = base
        print(f"  r = {r}: {base} {sym['shared'].get(r)} {sym['nested'].get(r)}", file=sys.stderr)

        def cols(path: str) -> list[str]:
            res = sym[path].get(r)
            if res is not None:
                return [f"{res['derive']:.3f}", f"{res['to_numpy']:.3f}"]
            if stopped.get(path) == r:
                return [f"> {4 * args.budget:.0f} s (stopped)", ""]
            return ["not tried", ""]
        sh, ne = sym["shared"].get(r), sym["nested"].get(r)
        ratio = f"{ne['derive'] / sh['derive']:,.1f}x" if sh and ne else ""
        diffs = ", ".join(f"{x['diff']:.1e}" if x else "-" for x in (sh, ne))
        print(f"| {r} | {base['states']} | {base['bonds']} | {base['load']:.3f} "
              f"| {base['numeric']:.3f} | {' | '.join(cols('shared'))} "
              f"| {sh['aux'] if sh else ''} | {' | '.join(cols('nested'))} | {ratio} | {diffs} |")
    print()
    for r, bound in ((10, 0.5), (30, 5.0)):
        if r in last:
            t = last[r]["numeric"]
            print(f"target r = {r}: numeric derive (to_numpy included) {t:.3f} s CPU "
                  f"(bound {bound} s): {'met' if t < bound else 'NOT met'}; with loading "
                  f"{t + last[r]['load']:.3f} s")
    if 10 in sym["shared"]:
        res = sym["shared"][10]
        t = res["derive"]
        print(f"target symbolic derivation r = 10 < 5 s: {t:.2f} s CPU "
              f"({res['aux']} auxiliaries; + to_numpy {res['to_numpy']:.2f} s): "
              f"{'met' if t < 5 else 'NOT met'}")
    elif 10 in sizes:
        print("target symbolic derivation r = 10 < 5 s: NOT met (shared path "
              + (f"stopped after {4 * args.budget:.0f} s CPU at r = {stopped['shared']})"
                 if "shared" in stopped else "skipped: a smaller size was over budget)"))
    big = max(sym["shared"], default=None)
    if big is not None:
        print(f"largest grid derived symbolically: r = {big} ({big * big} states) in "
              f"{sym['shared'][big]['derive']:.2f} s CPU")
    import math
    for path in ("shared", "nested"):
        done = sorted(k for k in sym[path] if k >= 3)
        if len(done) >= 2:
            a, b = done[0], done[-1]
            ta, tb = sym[path][a]["derive"], sym[path][b]["derive"]
            print(f"{path}: derive time grows like states^"
                  f"{math.log(tb / ta) / math.log((b * b) / (a * a)):.2f} (r = {a} -> {b})")
    print("symbolic = numeric to 1e-9 where they ran:", "ok" if ok else "FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
