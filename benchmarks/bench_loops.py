"""Algebraic loops that scale: the N-section resistive ladder, load + derive.

The ladder: ``Se:U`` -> 1-junction ``s0`` carrying ``R:R0``, then ``N``
sections, section ``k`` a 0-junction ``p{k}`` carrying the shunt ``R:G{k}``
bonded to a 1-junction ``s{k}`` carrying the series ``R:R{k}``; the last
1-junction ends in ``C:C`` (the only state). A ``De`` reads the first node.
Every resistor has its own symbol, and the causality leaves all of them in
one algebraic loop, so the loop solution is a continued fraction of depth N.

Run::

    python benchmarks/bench_loops.py [N ...]

prints seconds per N (best of a few runs under 0.1 s), the growth
exponent between successive sizes (1 is linear), and, up to N = 50, the
tree sizes (nodes) of the A, B, C, D entries: the loop solution is compact
as a DAG, but printing or ``to_numpy`` walk it as a tree.
"""
from __future__ import annotations

import math
import sys
import time

__all__ = ["resistive_ladder_yaml", "run", "main"]


def resistive_ladder_yaml(n: int) -> str:
    """Model file text of the ``n``-section resistive ladder ending in a capacitor."""
    lines = ["format: hybond/1", f"name: resistive_ladder_{n}", "parameters:",
             "  R0: {value: 1.5}", "  C: {value: 0.01}"]
    for k in range(1, n + 1):
        lines.append(f"  G{k}: {{value: {2 + k % 3}}}")
        lines.append(f"  R{k}: {{value: {0.5 + k % 4}}}")
    lines += ["elements:", "  U: {type: Se, value: 1}", "  s0: {type: '1'}",
              "  R0: {type: R, value: R0}", "  C: {type: C, value: C}", "  v1: {type: De}"]
    for k in range(1, n + 1):
        lines += [f"  p{k}: {{type: '0'}}", f"  G{k}: {{type: R, value: G{k}}}",
                  f"  s{k}: {{type: '1'}}", f"  R{k}: {{type: R, value: R{k}}}"]
    lines += ["bonds:", "  - U -> s0", "  - s0 -> R0", "  - s0 -> p1", "  - p1 -> v1"]
    for k in range(1, n + 1):
        nxt = f"p{k + 1}" if k < n else "C"
        lines += [f"  - p{k} -> G{k}", f"  - p{k} -> s{k}", f"  - s{k} -> R{k}",
                  f"  - s{k} -> {nxt}"]
    return "\n".join(lines) + "\n"


def run(n: int) -> tuple[float, object]:
    """Seconds to load the ``n``-section ladder from text and derive it, and the result."""
    import bondgraph

    text = resistive_ladder_yaml(n)
    best = math.inf
    for _ in range(5):
        t0 = time.perf_counter()
        ss = bondgraph.derive_state_space(bondgraph.loads(text))
        dt = time.perf_counter() - t0
        best = min(best, dt)
        if dt > 0.1:
            break
    assert ss.A.shape == (1, 1)
    return best, ss


def _nodes(e) -> int:
    import sympy

    return sum(1 for _ in sympy.preorder_traversal(e))


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    sizes = [int(a) for a in args] or [5, 10, 20, 50, 100, 200]
    print(f"{'N':>5} {'seconds':>9} {'growth':>7}  tree nodes of A, B, C, D")
    run(2)   # warm-up: the first derivation imports sympy (lazily) and fills its caches
    prev = None
    for n in sizes:
        t, ss = run(n)
        nodes = ", ".join(str(_nodes(M[0, 0])) for M in (ss.A, ss.B, ss.C, ss.D)) if n <= 50 else "-"
        if ss.aux:   # the loop solved in shared form: entries over named auxiliaries
            nodes += f" (over {len(ss.aux)} auxiliaries)"

        growth = ""
        if prev is not None and n != prev[0]:
            growth = f"{math.log(t / prev[1]) / math.log(n / prev[0]):7.2f}"
        print(f"{n:>5} {t:9.4f} {growth:>7}  {nodes}", flush=True)
        prev = (n, t)
    return 0


if __name__ == "__main__":
    sys.exit(main())
