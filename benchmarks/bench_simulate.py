"""Hybrid simulation speed: hybond's exact discretisation against scipy's solve_ivp with events.

The paper's system (``models/dc_motor_pump_tank.yaml``, valve closed at rest)
over 10^6 sample steps, two ways in the same run:

* **hybond**: :class:`bondgraph.simulate.Simulator` (modes derived once,
  outside the clock), chunked exact discretisation, guards checked per chunk,
  switching instants located with Brent's method;
* **solve_ivp**: the same hybrid automaton driven by hand, one
  ``scipy.integrate.solve_ivp`` call per mode visit with a terminal event
  function on the guard and ``t_eval`` on the same sample grid (DOP853,
  ``rtol=1e-10, atol=1e-12``).

Two cases: the paper's 10 s at ``dt = 1e-5`` s (4 switches), and 1000 s at
``dt = 1e-3`` s (542 switches). Prints samples per second of each, their
ratio, and how far apart the two answers are (largest state difference,
largest event-time difference), so speed is never bought with accuracy.

Run::

    python benchmarks/bench_simulate.py [--repeat 3] [--quick]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import bondgraph as bg  # noqa: E402
from bondgraph.simulation import Simulator  # noqa: E402

__all__ = ["run_hybond", "run_solve_ivp", "main"]

CASES = ((10.0, 1e-5), (1000.0, 1e-3))


def run_hybond(sim: Simulator, t_end: float):
    t0 = time.perf_counter()
    tr = sim.run(t_end)
    return time.perf_counter() - t0, tr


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
    t0 = time.perf_counter()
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
    return time.perf_counter() - t0, grid, X, events


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="best of N for hybond (default 3)")
    ap.add_argument("--quick", action="store_true", help="10x fewer steps")
    args = ap.parse_args(argv)
    model = bg.load(ROOT / "models" / "dc_motor_pump_tank.yaml")
    print("| case | method | time (s) | samples/s | solve_ivp / hybond | max abs dx vs hybond "
          "| max event-time diff (s) |")
    print("|---|---|---|---|---|---|---|")
    for t_end, dt in CASES:
        if args.quick:
            t_end /= 10
        t_setup = time.perf_counter()
        sim = Simulator(model, dt)
        t_setup = time.perf_counter() - t_setup
        best, tr = min((run_hybond(sim, t_end) for _ in range(args.repeat)), key=lambda r: r[0])
        steps = len(tr.t) - 1
        case = f"{t_end:g} s, dt = {dt:g} s ({steps:.0e} steps, {len(tr.events)} switches)"
        print(f"  {case}: hybond {best:.3f} s (setup {t_setup:.2f} s)", file=sys.stderr)
        print(f"| {case} | hybond | {best:.3f} | {steps / best:,.0f} | 1 | 0 | 0 |")
        mine = [e[0] for e in tr.events]
        for label, max_step in (("solve_ivp DOP853", np.inf),
                                ("solve_ivp DOP853, max_step 0.01", 0.01)):
            ts, grid, X, events = run_solve_ivp(model, t_end, dt, max_step)
            print(f"  {label}: {ts:.3f} s", file=sys.stderr)
            dx = float(np.max(np.abs(tr.x - X)))
            de = (float(np.max(np.abs(np.subtract(mine, events)), initial=0.0))
                  if len(mine) == len(events) else float("nan"))
            print(f"| | {label} | {ts:.3f} | {steps / ts:,.0f} | {ts / best:.1f}x | {dx:.1e} "
                  f"| {de:.1e} |")
    print()
    print(f"hybond: modes derived once before the clock (Simulator), best of {args.repeat}. "
          "solve_ivp: rtol 1e-10, atol 1e-12, terminal event functions, t_eval on the same "
          "grid; without max_step its long steps make the dense output (hence the samples and "
          "the event times) less accurate, with max_step 0.01 it agrees with hybond to "
          "~1e-9 (tests/test_simulate.py checks 1e-6 s on events, 1e-7 relative on states).")
    return 0


if __name__ == "__main__":
    sys.exit(main())
