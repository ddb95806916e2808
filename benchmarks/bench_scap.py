"""SCAP benchmark: causality of chains and ladders of 10^3 to 10^5 elements.

Run::

    python benchmarks/bench_scap.py [--sizes 1000,10000,100000] [--repeat 3]

Families (built in memory, so only :func:`bondgraph.assign_causality` is timed):

``chain``
    ``Se``, then stages ``1[I, R] -> TF -> 1[I, R] -> GY -> 0[C, R]`` joined in
    series: the two-ports pass and turn causality along the whole chain; the
    I behind each TF and the C behind each GY end in derivative causality (two
    storage elements in three), so the dependency search runs too.
``ladder``
    The RLC ladder ``Se``, then ``1[I, R] -> 0[C]`` stages: all integral, the
    common case.
``r-ladder``
    A resistive ladder ``Se``, then ``1[R] -> 0[R]`` stages: every R is
    assigned arbitrarily and the whole ladder is one algebraic loop, so the
    strongly connected component search runs over every bond.

Prints one table: elements, bonds, best wall and best CPU time, CPU
microseconds per bond, the per-bond ratio to the smallest size (1.0 = linear)
and the growth exponent (least-squares slope of log t over log bonds). The
brief's bound: 10^5 bonds under 2 s. Ratios and the bound use CPU time
(``time.process_time``) because the machine is shared: on a loaded machine the
wall time measures the other processes too.

If ``benchmarks/setup_anchors.sh`` has made the pyBondGraph venv, a second
table times that package's SCAP on the same RLC ladder (ratio = its CPU time
over hybond's; different interpreters, 3.13 against this one, so read it as an
order of magnitude). pyBondGraph rescans every junction until nothing changes
and refuses derivative causality, so the ladder is the only family it takes.
The same venv cross-checks the strokes of every bundled model (``models/``)
against pyBondGraph's, an independent SCAP.
"""
from __future__ import annotations

import argparse
import gc
import json
import math
import subprocess
import sys
import time
from pathlib import Path

from bondgraph import BondGraph, Element, assign_causality
from bondgraph.model import make_bonds

try:
    from bondgraph.model import make_elements
except ImportError:  # an older hybond (same-script runs from an old checkout)
    def make_elements(pairs):
        return [Element(n, t) for n, t in pairs]

__all__ = ["chain", "ladder", "r_ladder", "FAMILIES", "measure", "anchor_ladder",
           "crosscheck_models", "main"]


def _build(elements: list[tuple[str, str]], pairs: list[tuple[str, str]]) -> BondGraph:
    return BondGraph("bench", make_elements(elements), make_bonds(pairs))


def chain(n_elements: int) -> BondGraph:
    """Series chain through TF and GY (about ``n_elements`` elements)."""
    els, pairs = [("U", "Se")], []
    prev, k = "U", 0
    while len(els) < n_elements:
        a, t, b, g, c = f"a{k}", f"t{k}", f"b{k}", f"g{k}", f"c{k}"
        els += [(a, "1"), (f"Ia{k}", "I"), (f"Ra{k}", "R"), (t, "TF"), (b, "1"),
                (f"Ib{k}", "I"), (f"Rb{k}", "R"), (g, "GY"), (c, "0"), (f"Cc{k}", "C"),
                (f"Rc{k}", "R")]
        pairs += [(prev, a), (a, f"Ia{k}"), (a, f"Ra{k}"), (a, t), (t, b), (b, f"Ib{k}"),
                  (b, f"Rb{k}"), (b, g), (g, c), (c, f"Cc{k}"), (c, f"Rc{k}")]
        prev, k = c, k + 1
    return _build(els, pairs)


def ladder(n_elements: int) -> BondGraph:
    """RLC ladder ``Se, (1[I, R] -> 0[C])*``."""
    els, pairs = [("U", "Se")], []
    prev, k = "U", 0
    while len(els) < n_elements:
        a, c = f"s{k}", f"p{k}"
        els += [(a, "1"), (f"L{k}", "I"), (f"R{k}", "R"), (c, "0"), (f"C{k}", "C")]
        pairs += [(prev, a), (a, f"L{k}"), (a, f"R{k}"), (a, c), (c, f"C{k}")]
        prev, k = c, k + 1
    return _build(els, pairs)


def r_ladder(n_elements: int) -> BondGraph:
    """Resistive ladder ``Se, (1[R] -> 0[R])*``: one algebraic loop."""
    els, pairs = [("U", "Se")], []
    prev, k = "U", 0
    while len(els) < n_elements:
        a, c = f"s{k}", f"p{k}"
        els += [(a, "1"), (f"Rs{k}", "R"), (c, "0"), (f"Rp{k}", "R")]
        pairs += [(prev, a), (a, f"Rs{k}"), (a, c), (c, f"Rp{k}")]
        prev, k = c, k + 1
    return _build(els, pairs)


FAMILIES = {"chain": chain, "ladder": ladder, "r-ladder": r_ladder}


def measure(model: BondGraph, repeat: int = 3) -> tuple[float, float]:
    """Best wall and best CPU time of ``assign_causality(model)`` over ``repeat`` runs, s."""
    wall = cpu = math.inf
    for _ in range(repeat):
        gc.collect()
        t0, c0 = time.perf_counter(), time.process_time()
        assign_causality(model)
        wall = min(wall, time.perf_counter() - t0)
        cpu = min(cpu, time.process_time() - c0)
    return wall, cpu


ANCHOR_PYTHON = Path(__file__).resolve().parent / ".anchors" / "pybondgraph" / "bin" / "python"

# Run with the anchor's interpreter: the same RLC ladder in pyBondGraph's API,
# CPU time of its SCAP only; it raises on derivative causality, so finishing
# also says every storage element is integral (checked against hybond).
_ANCHOR_SCRIPT = """
import sys, time
from pyBondGraph import (BondGraph, Capacitor, Inductor, OneJunction, Resistor,
                         SourceEffort, ZeroJunction)
n = int(sys.argv[1])
g = BondGraph("ladder")
up = SourceEffort("Se", "u")
for k in range(n):
    one, zero = OneJunction(f"s{k}"), ZeroJunction(f"p{k}")
    g.connect(up, one)
    g.connect(one, Inductor(f"L{k}", f"L{k}"))
    g.connect(one, Resistor(f"R{k}", f"R{k}"))
    g.connect(one, zero)
    g.connect(zero, Capacitor(f"C{k}", f"C{k}"))
    up = zero
t = time.process_time()
g.assign_causality()
print(time.process_time() - t, len(g.bonds))
"""


def anchor_ladder(n_elements: int, timeout: float = 120.0) -> tuple[float, int] | str:
    """CPU seconds and bond count of pyBondGraph's SCAP on the ladder, or why not."""
    if not ANCHOR_PYTHON.exists():
        return "not installed (benchmarks/setup_anchors.sh)"
    stages = (n_elements - 1 + 4) // 5
    try:
        out = subprocess.run([str(ANCHOR_PYTHON), "-c", _ANCHOR_SCRIPT, str(stages)],
                             capture_output=True, text=True, timeout=timeout, check=True)
    except subprocess.TimeoutExpired:
        # Measured: building the model is what takes the time (its connect()
        # grows quadratically: 2.7 s for 10^4 bonds, 10 s for 2 10^4).
        return f"> {timeout:.0f} s, model construction (quadratic connect())"
    except (subprocess.SubprocessError, OSError) as exc:
        return f"failed: {exc}"
    t, nb = out.stdout.split()
    return float(t), int(nb)


# Strokes of pyBondGraph's SCAP on a bond graph given as JSON (element types,
# bonds); printed as bond -> element at the stroke end, hybond's convention.
_STROKES_SCRIPT = """
import json, sys
from pyBondGraph import (BondGraph, Capacitor, Gyrator, Inductor, OneJunction, Resistor,
                         SourceEffort, SourceFlow, Transformer, ZeroJunction)
from pyBondGraph.core import Causality
spec = json.loads(sys.stdin.read())
cls = {"Se": SourceEffort, "Sf": SourceFlow, "C": Capacitor, "I": Inductor, "R": Resistor,
       "TF": Transformer, "GY": Gyrator, "1": OneJunction, "0": ZeroJunction}
nodes = {n: (cls[k](n) if k in "01" else cls[k](n, "v_" + n)) for n, k in spec["elements"]}
g = BondGraph("x")
made = [g.connect(nodes[t], nodes[h]) for _, t, h in spec["bonds"]]
g.assign_causality()
print(json.dumps({name: (h if b.causality == Causality.EFFORT_OUT else t)
                  for (name, t, h), b in zip(spec["bonds"], made)}))
"""


def crosscheck_models(paths: list[Path]) -> list[str]:
    """Compare hybond's strokes with pyBondGraph's on model files (last mode with
    nothing off; detectors left out; modulated sources skipped). One line each."""
    from bondgraph import load

    lines = []
    for path in paths:
        m = load(path)
        modes = [k for k, v in m.modes.items() if not v.off]
        if not modes or any(e.type in ("MSe", "MSf") for e in m.elements.values()):
            lines.append(f"{path.name}: skipped (no mode without switches off, or modulated)")
            continue
        keep = [b for b in m.bonds
                if not (m.elements[b.tail].is_detector or m.elements[b.head].is_detector)]
        spec = {"elements": [(e.name, e.type) for e in m.elements.values() if not e.is_detector],
                "bonds": [(b.name, b.tail, b.head) for b in keep]}
        try:
            out = subprocess.run([str(ANCHOR_PYTHON), "-c", _STROKES_SCRIPT], input=json.dumps(spec),
                                 capture_output=True, text=True, timeout=120, check=True)
        except (subprocess.SubprocessError, OSError) as exc:
            lines.append(f"{path.name}: pyBondGraph failed ({type(exc).__name__})")
            continue
        theirs = json.loads(out.stdout)
        ours = assign_causality(m, modes[-1]).strokes
        diff = sorted(b for b in theirs if theirs[b] != ours[b])
        lines.append(f"{path.name} (mode {modes[-1]}): {len(theirs)} bonds, "
                     + (f"DIFFERENT strokes on {', '.join(diff)}" if diff else "identical strokes"))
    return lines


def _slope(xs: list[float], ys: list[float]) -> float:
    lx, ly = [math.log(x) for x in xs], [math.log(y) for y in ys]
    mx, my = sum(lx) / len(lx), sum(ly) / len(ly)
    den = sum((x - mx) ** 2 for x in lx)
    return sum((x - mx) * (y - my) for x, y in zip(lx, ly)) / den if den else float("nan")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1000,10000,100000",
                    help="element counts, comma-separated (default 1000,10000,100000)")
    ap.add_argument("--repeat", type=int, default=3, help="runs per size, best kept")
    ap.add_argument("--families", default=",".join(FAMILIES))
    ap.add_argument("--no-anchor", action="store_true",
                    help="skip the pyBondGraph comparison (benchmarks/setup_anchors.sh)")
    args = ap.parse_args(argv)
    sys.stdout.reconfigure(line_buffering=True)   # rows appear as they are measured
    sizes = [int(s) for s in args.sizes.split(",")]
    print(f"{'family':9} {'elements':>9} {'bonds':>9} {'wall [s]':>9} {'cpu [s]':>8} "
          f"{'us/bond':>8} {'ratio':>6}  notes")
    worst_1e5 = worst_wall = 0.0
    for fam in args.families.split(","):
        per_bond0, xs, ys = None, [], []
        for n in sizes:
            model = FAMILIES[fam](n)
            r = assign_causality(model)
            wall, t = measure(model, args.repeat)
            nb = len(model.bonds)
            per_bond = t / nb
            per_bond0 = per_bond0 or per_bond
            xs.append(nb)
            ys.append(t)
            if nb >= 100_000:
                worst_1e5 = max(worst_1e5, t * 100_000 / nb)
                worst_wall = max(worst_wall, wall * 100_000 / nb)
            notes = (f"{len(r.states)} states, {len(r.derivative)} derivative, "
                     f"{len(r.algebraic_loops)} loop(s), "
                     f"{sum(d.severity == 'error' for d in r.diagnostics)} errors")
            print(f"{fam:9} {len(model.elements):9d} {nb:9d} {wall:9.3f} {t:8.3f} "
                  f"{per_bond * 1e6:8.2f} {per_bond / per_bond0:6.2f}  {notes}")
        if len(xs) > 1:
            print(f"{fam:9} growth exponent (log t / log bonds): {_slope(xs, ys):.2f}")
    if not args.no_anchor and "ladder" in args.families.split(","):
        print("\nanchor: pyBondGraph 0.4.1 assign_causality on the same RLC ladder "
              "(its own venv, Python 3.13; CPU s)")
        print(f"{'bonds':>9} {'pyBondGraph':>12} {'hybond':>8} {'ratio':>6}")
        for n in sizes:
            model = ladder(n)
            got = anchor_ladder(n)
            if isinstance(got, str):
                print(f"{len(model.bonds):9d}  {got}")
                break
            t_anchor, nb = got
            r = assign_causality(model)
            assert nb == len(model.bonds) and len(r.states) == len(model.storage_elements)
            _, t = measure(model, args.repeat)
            print(f"{nb:9d} {t_anchor:12.3f} {t:8.3f} {t_anchor / t:6.1f}")
    if not args.no_anchor and ANCHOR_PYTHON.exists():
        models = sorted((Path(__file__).resolve().parent.parent / "models").glob("*.yaml"))
        print("\ncross-check: causal strokes of pyBondGraph's SCAP on the bundled models")
        for line in crosscheck_models(models):
            print("  " + line)
    if worst_1e5:
        verdict = "ok" if worst_1e5 < 2.0 else "TOO SLOW"
        print(f"10^5 bonds, worst family: {worst_1e5:.3f} s CPU, {worst_wall:.3f} s wall "
              f"(bound 2 s): {verdict}")
        return 0 if worst_1e5 < 2.0 else 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
