"""Hybrid simulation speed: hybond's exact discretisation against scipy's solve_ivp with events.

The paper's system (``models/dc_motor_pump_tank.yaml``, valve closed at rest)
over 10^6 sample steps, two ways in the same run:

* **hybond**: :class:`bondgraph.simulation.Simulator` (modes derived once,
  outside the clock), chunked exact discretisation, guards checked per chunk,
  switching instants located with Brent's method, twice: on the compiled
  kernel (numba, ``bondgraph.flow_kernel``) and on the numpy reference path
  (``HYBOND_KERNELS=0``), whose results the kernel must equal;
* **solve_ivp**: the same hybrid automaton driven by hand, one
  ``scipy.integrate.solve_ivp`` call per mode visit with a terminal event
  function on the guard and ``t_eval`` on the same sample grid (DOP853,
  ``rtol=1e-10, atol=1e-12``).

Two cases: the paper's 10 s at ``dt = 1e-5`` s (4 switches), and 1000 s at
``dt = 1e-3`` s (542 switches). Prints samples per second of each, their
ratio, and how far apart the two answers are (largest state difference,
largest event-time difference), so speed is never bought with accuracy.

Times are CPU seconds of this process (``time.process_time``), so that the
other load of a shared machine does not inflate them; the whole ``run``
is timed, trajectory assembly included (``t, x, u, y, y_measured, mode``:
about 120 bytes a sample, written once). A last case runs 10^7 samples in a
child process and reports the peak of the memory allocated during the run
(``tracemalloc``, numpy's buffers included) against the size of the arrays it
returns: a ratio of 1 means no temporaries beyond the result.

Run::

    python benchmarks/bench_simulate.py [--repeat 3] [--quick]
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import bondgraph as bg  # noqa: E402
from bondgraph import compiled  # noqa: E402
from bondgraph.simulation import Simulator  # noqa: E402

__all__ = ["run_hybond", "run_solve_ivp", "main"]

CASES = ((10.0, 1e-5), (1000.0, 1e-3))


def run_hybond(sim: Simulator, t_end: float):
    t0 = time.process_time()
    tr = sim.run(t_end)
    return time.process_time() - t0, tr


def run_solve_ivp(model, t_end: float, dt: float, max_step: float = np.inf):
    """The hybrid run with solve_ivp + terminal events, samples on the same grid."""
    systems = {m: bg.derive_state_space(model, m, states="coenergy") for m in model.modes}
    num = {m: s.to_numpy() for m, s in systems.items()}
    u = systems["closed"].u0
    guards = {"closed": (2, 1.5, +1, "open"), "open": (2, 0.8, -1, "closed")}
    n = int(round(t_end / dt)) + 1
    grid = np.arange(n) * dt
    X = np.empty((n, 3))
    events = []
    t, x, mode = 0.0, np.zeros(3), "closed"
    t0 = time.process_time()
    while t < t_end:
        A, B, _, _ = num[mode]
        Bu = B @ u
        j, level, direction, target = guards[mode]

        def ev(t, x, j=j, level=level):
            return x[j] - level
        ev.terminal, ev.direction = True, direction
        sel = (grid >= t) & (grid <= t_end)
        sol = solve_ivp(lambda t, x: A @ x + Bu, (t, t_end), x, method="DOP853", rtol=1e-10,
                        atol=1e-12, events=ev, t_eval=grid[sel], max_step=max_step)
        X[np.flatnonzero(sel)[:sol.y.shape[1]]] = sol.y.T
        t, x = sol.t[-1], sol.y[:, -1]
        if sol.status == 1:
            t, x = sol.t_events[0][0], sol.y_events[0][0]
            events.append(t)
            mode = target
    return time.process_time() - t0, grid, X, events


_MEMORY_CHILD = """
import json, sys, time, tracemalloc
sys.path.insert(0, {root!r})
import bondgraph as bg
from bondgraph.simulation import Simulator
sim = Simulator(bg.load({model!r}), {dt!r})
sim.run(10 * {dt!r})
tracemalloc.start()
t0 = time.process_time()
tr = sim.run({t_end!r})
cpu = time.process_time() - t0
_, peak = tracemalloc.get_traced_memory()
out = sum(a.nbytes for a in (tr.t, tr.x, tr.u, tr.u_nominal, tr.y, tr.y_measured, tr.mode))
out += 0 if tr.flow_mode is tr.mode else tr.flow_mode.nbytes
print(json.dumps(dict(grown=peak, returned=out, samples=len(tr.t), cpu=cpu)))
"""


def memory_case(t_end: float, dt: float, kernels: bool) -> dict:
    """Peak memory of one long run in a fresh process, against what it returns."""
    code = _MEMORY_CHILD.format(root=str(ROOT), model=str(ROOT / "models" / "dc_motor_pump_tank.yaml"),
                                dt=dt, t_end=t_end)
    env = dict(__import__("os").environ, HYBOND_KERNELS="1" if kernels else "0")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="best of N for hybond (default 3)")
    ap.add_argument("--quick", action="store_true", help="10x fewer steps")
    args = ap.parse_args(argv)
    model = bg.load(ROOT / "models" / "dc_motor_pump_tank.yaml")
    print(f"kernels: {'numba ' + __import__('numba').__version__ if compiled.available() else 'numba not installed (reference path only)'}")
    print()
    print("| case | method | CPU s | samples/s | x reference path | max rel dx vs kernel "
          "| max event-time diff (s) |")
    print("|---|---|---|---|---|---|---|")
    ok = True
    for t_end, dt in CASES:
        if args.quick:
            t_end /= 10
        runs = {}
        for label, flag in (("hybond, compiled kernel", True), ("hybond, numpy reference path", False)):
            if flag and not compiled.available():
                continue
            with compiled.use_kernels(flag):
                sim = Simulator(model, dt)
                sim.run(10 * dt)  # compile / fill the caches before the clock
                sim.run(t_end)    # and let the allocator settle on the sizes of this case
                runs[label] = min((run_hybond(sim, t_end) for _ in range(args.repeat)),
                                  key=lambda r: r[0])
        first = next(iter(runs.values()))[1]
        steps = len(first.t) - 1
        case = f"{t_end:g} s, dt = {dt:g} s ({steps:.0e} steps, {len(first.events)} switches)"
        ref_time = runs["hybond, numpy reference path"][0]
        scale = np.maximum(np.abs(first.x).max(axis=0), 1e-300)
        mine = [e[0] for e in first.events]
        rows = [(label, ts, tr.x, [e[0] for e in tr.events]) for label, (ts, tr) in runs.items()]
        for label, max_step in (("solve_ivp DOP853", np.inf), ("solve_ivp DOP853, max_step 0.01", 0.01)):
            ts, grid, X, events = run_solve_ivp(model, t_end, dt, max_step)
            rows.append((label, ts, X, events))
        for k, (label, ts, X, events) in enumerate(rows):
            dx = float(np.max(np.abs(first.x - X) / scale))
            de = (float(np.max(np.abs(np.subtract(mine, events)), initial=0.0))
                  if len(mine) == len(events) else float("nan"))
            if label == "hybond, numpy reference path" and not (dx <= 1e-9 and de <= 1e-9):
                ok = False
            print(f"  {case}: {label} {ts:.3f} s", file=sys.stderr)
            print(f"| {case if k == 0 else ''} | {label} | {ts:.3f} | {steps / ts:,.0f} "
                  f"| {ref_time / ts:.1f}x | {dx:.1e} | {de:.1e} |")
    print()
    print(f"hybond: modes derived and kernels compiled before the clock, best of {args.repeat}, "
          "the whole Simulator.run (trajectory assembly included). solve_ivp: rtol 1e-10, atol "
          "1e-12, terminal event functions, t_eval on the same grid; without max_step its long "
          "steps make the dense output (hence the samples and the event times) less accurate, "
          "with max_step 0.01 it agrees with hybond to ~1e-9.")
    print()
    t_end, dt = (1000.0, 1e-4) if not args.quick else (100.0, 1e-4)
    print(f"Memory of one long run ({t_end:g} s at dt = {dt:g} s, fresh process, peak of the "
          "memory allocated during the run (tracemalloc) against the bytes of the arrays returned):")
    print()
    print("| path | samples | CPU s (traced) | returned MB | peak allocated MB | peak / returned |")
    print("|---|---:|---:|---:|---:|---:|")
    for label, flag in (("compiled kernel", True), ("numpy reference", False)):
        if flag and not compiled.available():
            continue
        m = memory_case(t_end, dt, flag)
        ratio = m["grown"] / m["returned"]
        print(f"| {label} | {m['samples']:,} | {m['cpu']:.2f} | {m['returned'] / 1e6:,.0f} "
              f"| {m['grown'] / 1e6:,.0f} | {ratio:.2f} |")
        print(f"  memory {label}: {ratio:.2f}", file=sys.stderr)
    print()
    print("equality of the kernel and the reference path (states 1e-9 relative, event times "
          f"1e-9 s): {'ok' if ok else 'FAILED'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
