"""Drawing benchmark: layout and full rendering of RLC ladders of growing size.

The N-stage ladder (``Se``, then N times 1-junction[I, R] -> 0-junction[C], a
``Df`` on the first junction) has ``5 N + 2`` bonds. For each N the script
times

* ``layout``: :func:`bondgraph.layout.bond_graph_layout` alone (geometry),
* ``draw``:   :func:`bondgraph.draw.draw` with given causality (labels,
  measurement, bonds, strokes, bond labels),
* ``svg``:    writing the SVG of that figure,

best of ``--repeat`` runs, and prints seconds, microseconds per bond and the
growth exponent (least-squares slope of log t over log N; 1 = linear).

Run::

    python benchmarks/bench_draw.py [--sizes 10,100,1000,3000] [--repeat 3]
"""
from __future__ import annotations

import argparse
import io
import math
import time

from bondgraph import assign_causality
from bondgraph.draw import draw
from bondgraph.layout import bond_graph_layout
from bondgraph.model import BondGraph, Element, make_bonds


def ladder(n: int) -> BondGraph:
    els = [Element("U", "Se"), Element("y", "Df")]
    pairs = []
    prev = "U"
    for k in range(n):
        s, p = f"s{k}", f"p{k}"
        els += [Element(s, "1"), Element(f"L{k}", "I"), Element(f"R{k}", "R"),
                Element(p, "0"), Element(f"C{k}", "C")]
        pairs += [(prev, s), (s, f"L{k}"), (s, f"R{k}"), (s, p), (p, f"C{k}")]
        prev = p
    pairs.append(("s0", "y"))
    return BondGraph(f"ladder{n}", els, make_bonds(pairs))


def best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def slope(ns, ts) -> float:
    xs = [math.log(n) for n in ns]
    ys = [math.log(t) for t in ts]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    return sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="10,100,1000,3000")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]

    draw(ladder(2))  # warm the imports and font caches outside the clock
    rows = []
    print(f"{'N':>6} {'bonds':>6} {'layout s':>10} {'draw s':>9} {'svg s':>8} "
          f"{'layout us/bond':>15} {'draw us/bond':>13}")
    for n in sizes:
        model = ladder(n)
        nb = len(model.bonds)
        causality = assign_causality(model)
        t_lay = best(lambda: bond_graph_layout(model), args.repeat)
        figs = []
        t_draw = best(lambda: figs.append(draw(model, causality=causality)), args.repeat)
        t_svg = best(lambda: figs[-1].savefig(io.StringIO(), format="svg"),
                     max(1, args.repeat - 2))
        rows.append((n, t_lay, t_draw, t_svg))
        print(f"{n:>6} {nb:>6} {t_lay:>10.4f} {t_draw:>9.3f} {t_svg:>8.3f} "
              f"{1e6 * t_lay / nb:>15.1f} {1e6 * t_draw / nb:>13.1f}")
    if len(rows) > 1:
        ns = [r[0] for r in rows]
        print(f"growth exponent: layout {slope(ns, [r[1] for r in rows]):.2f}, "
              f"draw {slope(ns, [r[2] for r in rows]):.2f}, "
              f"svg {slope(ns, [r[3] for r in rows]):.2f}  (1 = linear)")


if __name__ == "__main__":
    main()
