"""hybond side of the RLC ladder benchmark: load the N-stage ladder from YAML and derive.

The ladder (same as ``benchmarks/anchors/_ladder.py``): ``Se`` (input ``u``),
then ``N`` stages, stage ``k`` a 1-junction carrying ``I:L_k`` and
``R:R_k``, bonded to a 0-junction carrying ``C:C_k``; every stage has its own
parameters ``L_k, R_k, C_k``, so the result is ``2 N`` symbolic states.

:func:`run_hybond` is imported by the combined runner; run this file alone to
print hybond's times and growth::

    python benchmarks/bench_derive_hybond.py [N ...]
"""
from __future__ import annotations

import os
import sys
import tempfile
import time

__all__ = ["ladder_yaml", "run_hybond", "check_ladder"]


def ladder_yaml(n: int, output: bool = False) -> str:
    """Model file text of the ``n``-stage ladder (optionally with a De on the last C)."""
    lines = ["format: hybond/1", f"name: rlc_ladder_{n}", "parameters:"]
    for k in range(1, n + 1):
        lines.append(f"  L_{k}: {{value: {1 + k % 3}}}")
        lines.append(f"  R_{k}: {{value: {0.5 + k % 2}}}")
        lines.append(f"  C_{k}: {{value: {2 + k % 5}}}")
    lines += ["elements:", "  u: {type: Se, value: 1}"]
    for k in range(1, n + 1):
        lines += [f"  s{k}: {{type: '1'}}", f"  L_{k}: {{type: I, value: L_{k}}}",
                  f"  R_{k}: {{type: R, value: R_{k}}}", f"  p{k}: {{type: '0'}}",
                  f"  C_{k}: {{type: C, value: C_{k}}}"]
    if output:
        lines.append("  y: {type: De}")
    lines.append("bonds:")
    prev = "u"
    for k in range(1, n + 1):
        lines += [f"  - {prev} -> s{k}", f"  - s{k} -> L_{k}", f"  - s{k} -> R_{k}",
                  f"  - s{k} -> p{k}", f"  - p{k} -> C_{k}"]
        prev = f"p{k}"
    if output:
        lines.append(f"  - p{n} -> y")
    return "\n".join(lines) + "\n"


def run_hybond(N: int, *, check: bool = False, output: bool = False) -> float:
    """Seconds to load the ``N``-stage ladder from a YAML file and derive its state space.

    The file is written before the clock starts; loading (parsing, validation)
    and derivation (causality, equations, matrices) are timed together, in
    this process, with the sympy cache as it is. ``check=True`` verifies the
    result against the hand derivation after timing.
    """
    import bondgraph

    text = ladder_yaml(N, output=output)
    fd, path = tempfile.mkstemp(suffix=".yaml", prefix=f"ladder{N}_")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        t0 = time.perf_counter()
        model = bondgraph.load(path)
        ss = bondgraph.derive_state_space(model)
        seconds = time.perf_counter() - t0
    finally:
        os.unlink(path)
    if check:
        problems = check_ladder(N, ss)
        if problems:
            raise AssertionError("; ".join(problems))
    return seconds


def check_ladder(n: int, ss) -> list[str]:
    """Compare a derived ladder with the hand derivation (dp_k = e_{k-1} - R_k f_k - e_k, ...)."""
    import sympy

    S = lambda name: sympy.Symbol(name, real=True)  # noqa: E731
    if ss.states != [f"{p}_{c}_{k}" for k in range(1, n + 1) for p, c in (("p", "L"), ("q", "C"))]:
        return [f"unexpected states {ss.states[:4]}..."]
    problems = []
    x = sympy.Matrix([S(s) for s in ss.states])
    rhs = ss.A * x + ss.B * sympy.Matrix([S("u_in")])
    for k in range(1, n + 1):
        L, R, C = S(f"L_{k}"), S(f"R_{k}"), S(f"C_{k}")
        p, q = S(f"p_L_{k}"), S(f"q_C_{k}")
        e_prev = S("u_in") if k == 1 else S(f"q_C_{k - 1}") / S(f"C_{k - 1}")
        dp = e_prev - R * p / L - q / C
        dq = p / L - (S(f"p_L_{k + 1}") / S(f"L_{k + 1}") if k < n else 0)
        for got, want, name in ((rhs[2 * k - 2], dp, p), (rhs[2 * k - 1], dq, q)):
            if sympy.expand(got - want) != 0:
                problems.append(f"d{name}/dt = {got}, expected {want}")
    return problems


def main(argv: list[str]) -> int:
    import math

    sizes = [int(a) for a in argv] or [10, 40, 80, 1000]
    run_hybond(5)   # warm the imports, as a long-running process would be
    print("hybond, RLC ladder, load from YAML + derive (best of 3 below 2 s)")
    print(f"{'N':>6} {'states':>7} {'wall s':>9} {'cpu s':>9} {'cpu ms/stage':>13}")
    results = []
    for n in sizes:
        best_wall = best_cpu = math.inf
        for rep in range(3):
            c0 = time.process_time()
            wall = run_hybond(n, check=(n <= 80 and rep == 0))
            cpu = time.process_time() - c0
            best_wall, best_cpu = min(best_wall, wall), min(best_cpu, cpu)
            if wall > 2.0:
                break
        results.append((n, best_cpu))
        print(f"{n:>6} {2 * n:>7} {best_wall:>9.4f} {best_cpu:>9.4f} {1e3 * best_cpu / n:>13.3f}")
    if len(results) >= 2:
        xs = [math.log(n) for n, _ in results]
        ys = [math.log(t) for _, t in results]
        mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
        slope = (sum((x - mx) * (y - my) for x, y in zip(xs, ys))
                 / sum((x - mx) ** 2 for x in xs))
        print(f"growth exponent (least squares of log cpu time on log N): {slope:.2f} "
              f"(1 = linear)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
