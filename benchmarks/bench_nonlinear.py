"""Nonlinear derivation and simulation: an N-stage chain of orifice-coupled tanks.

The chain: a pump (MSf, a signal ``w`` plus a sinusoid in ``t``) fills tank 1;
tank k drains into tank k+1 through an orifice ``f = K_k sign(e) sqrt|e|``;
the last tank drains to the ground. Every stage has its own symbols
``A_k, K_k``: N states, all parameters symbolic.

* **derivation**: ``bondgraph.loads`` + ``bondgraph.derive_equations`` for
  N = 10, 100, 1000 (seconds, and seconds per stage: near-constant means
  near-linear growth);
* **simulation**: ``bondgraph.simulate`` (nonlinear path: LSODA with the
  compiled Jacobian, modes derived and compiled outside the clock) against
  ``scipy.integrate.solve_ivp`` (LSODA, same tolerances, analytic Jacobian)
  on the same equations written in numpy by hand, N = 10 and 100, in the same
  run: samples per second, integrator steps (right-hand-side calls) per second,
  their ratio and the largest relative difference of the two answers.

Run::

    python benchmarks/bench_nonlinear.py [--sizes 10,100,1000] [--quick]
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
from bondgraph.nonlinear_simulation import NonlinearSimulator  # noqa: E402

__all__ = ["chain_text", "main"]


def chain_text(n: int) -> str:
    lines = ["format: hybond/1", f"name: chain{n}", "parameters:"]
    for k in range(n):
        lines.append(f"  A{k}: {1.0 + 0.01 * k}")
        lines.append(f"  K{k}: {0.5 + 0.001 * k}")
    lines += ["signals: [w]", "elements:", '  P: {type: MSf, value: "0.6 + 0.2*sin(t) + w"}']
    bonds = ["P -> J0"]
    for k in range(n):
        lines.append(f'  J{k}: {{type: "0"}}')
        lines.append(f"  T{k}: {{type: C, value: A{k}}}")
        bonds.append(f"J{k} -> T{k}")
        lines.append(f'  j{k}: {{type: "1"}}')
        lines.append(f'  R{k}: {{type: R, law: "f = K{k}*sign(e)*sqrt(abs(e))"}}')
        if k + 1 < n:
            bonds += [f"J{k} -> j{k}", f"j{k} -> J{k + 1}", f"j{k} -> R{k}"]
        else:
            bonds += [f"J{k} -> j{k}", f"j{k} -> R{k}"]
    lines.append(f"  h{n - 1}: {{type: De}}")
    bonds.append(f"J{n - 1} -> h{n - 1}")
    lines.append("bonds:")
    lines += [f"  - {b}" for b in bonds]
    return "\n".join(lines) + "\n"


def bench_derive(n: int) -> tuple[float, int]:
    t0 = time.perf_counter()
    m = bg.loads(chain_text(n))
    eqs = bg.derive_equations(m, states="coenergy")
    return time.perf_counter() - t0, len(eqs.states)


def _hand_rhs(n: int):
    A = 1.0 + 0.01 * np.arange(n)
    K = 0.5 + 0.001 * np.arange(n)

    def flows(h):
        d = np.empty(n)
        d[:-1] = h[:-1] - h[1:]
        d[-1] = h[-1]
        return K * np.sign(d) * np.sqrt(np.abs(d))

    def rhs(t, h):
        q = flows(h)
        dh = -q
        dh[1:] += q[:-1]
        dh[0] += 0.6 + 0.2 * np.sin(t)
        return dh / A

    def jac(t, h):
        d = np.empty(n)
        d[:-1] = h[:-1] - h[1:]
        d[-1] = h[-1]
        g = K / (2.0 * np.sqrt(np.maximum(np.abs(d), 1e-300)))   # dq_k/dd_k
        J = np.zeros((n, n))
        for k in range(n):
            # q_k depends on h_k (+g) and h_{k+1} (-g); it leaves k, enters k+1.
            J[k, k] -= g[k]
            if k + 1 < n:
                J[k, k + 1] += g[k]
                J[k + 1, k] += g[k]
                J[k + 1, k + 1] -= g[k]
        return J / A[:, None]
    return rhs, jac


def bench_simulate(n: int, t_end: float, dt: float) -> dict:
    m = bg.loads(chain_text(n))
    x0 = {f"e_T{k}": 1.0 + 0.5 * (n - k) / n for k in range(n)}
    sim = NonlinearSimulator(m, dt, states="coenergy", rtol=1e-8, atol=1e-10)
    sim.system(m.resolve_mode(None))       # derive + compile outside the clock
    calls = {"n": 0}
    cf = sim.system(m.resolve_mode(None)).cf
    f0 = cf.f

    def counted(t, x, u):
        calls["n"] += 1
        return f0(t, x, u)
    cf.f = counted
    t0 = time.perf_counter()
    tr = sim.run(t_end, x0=x0, inputs={"w": 0.0})
    t_h = time.perf_counter() - t0
    rhs, jac = _hand_rhs(n)
    grid = np.arange(round(t_end / dt) + 1) * dt
    t0 = time.perf_counter()
    ref = solve_ivp(rhs, (0, t_end), np.array(list(x0.values())), t_eval=grid, method="LSODA",
                    jac=jac, rtol=1e-8, atol=1e-10)
    t_s = time.perf_counter() - t0
    err = float(np.max(np.abs(tr.x - ref.y.T) / np.maximum(np.abs(ref.y.T), 1e-9)))
    return {"n": n, "samples": grid.size, "hybond_s": t_h, "solve_ivp_s": t_s,
            "hybond_rhs": calls["n"], "solve_ivp_rhs": int(ref.nfev), "err": err}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="10,100,1000")
    ap.add_argument("--quick", action="store_true", help="sizes 10,100 and a short run")
    args = ap.parse_args(argv)
    sizes = [10, 100] if args.quick else [int(s) for s in args.sizes.split(",")]
    print("## Nonlinear derivation: N-stage orifice-coupled tank chain (load + derive_equations)\n")
    print("| N | states | seconds | ms per stage |")
    print("|---:|---:|---:|---:|")
    for n in sizes:
        print(f"  derive N = {n} ...", file=sys.stderr, flush=True)
        sec, ns = bench_derive(n)
        print(f"| {n} | {ns} | {sec:.3f} | {1000 * sec / n:.2f} |", flush=True)
    print("\n## Nonlinear simulation against solve_ivp on the same equations (same run)\n")
    print("| N | samples | hybond s | solve_ivp s | hybond samples/s | solve_ivp samples/s "
          "| ratio | hybond rhs calls/s | solve_ivp rhs calls/s | max rel. difference |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    bad = False
    for n in [s for s in sizes if s <= 100]:
        print(f"  simulate N = {n} ...", file=sys.stderr, flush=True)
        r = bench_simulate(n, 20.0 if args.quick else 100.0, 0.01)
        bad |= r["err"] > 1e-5
        print(f"| {n} | {r['samples']} | {r['hybond_s']:.3f} | {r['solve_ivp_s']:.3f} | "
              f"{r['samples'] / r['hybond_s']:.0f} | {r['samples'] / r['solve_ivp_s']:.0f} | "
              f"{r['solve_ivp_s'] / r['hybond_s']:.2f} | {r['hybond_rhs'] / r['hybond_s']:.0f} | "
              f"{r['solve_ivp_rhs'] / r['solve_ivp_s']:.0f} | {r['err']:.1e} |", flush=True)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
