"""Anchor adapter: pyBondGraph 0.4.1 (Python >= 3.13), in its own venv.

Builds the N-stage RLC ladder with the documented API (``BondGraph.connect``,
``SourceEffort``, ``OneJunction``/``ZeroJunction``, ``Inductor``, ``Resistor``,
``Capacitor``; causality by the package's SCAP) and derives the linear state
space with ``BondGraph.get_state_space()``, the README's path, which returns
``A, B`` (and ``C, D`` over every bond's effort and flow).  The state equations
checked are ``dx/dt = A x + B u``.  Nearly all of the time is the package's
``sympy.solve`` over all bond variables in ``get_solution_equations()``; the
Jacobians that follow are a few per cent.  sympy's cache size was tried and
makes no useful difference (see benchmarks/README.md).

Usage: ``python pybondgraph.py N [--show]``; prints one JSON line (see
``_ladder.run``).
"""

import sympy

from pyBondGraph import BondGraph, Capacitor, Inductor, OneJunction, Resistor, SourceEffort, ZeroJunction

import _ladder


def build(n):
    graph = BondGraph("ladder")
    upstream = SourceEffort("Se", "u")
    for k in range(1, n + 1):
        L, R, C, _, _ = _ladder.names(k)
        one = OneJunction(f"one_{k}")
        zero = ZeroJunction(f"zero_{k}")
        graph.connect(upstream, one)
        graph.connect(one, Inductor(f"I{k}", L))
        graph.connect(one, Resistor(f"R{k}", R))
        graph.connect(one, zero)
        graph.connect(zero, Capacitor(f"C{k}", C))
        upstream = zero
    return graph


def build_and_derive(n):
    graph = build(n)
    A, B, _, _, x, n_states, _, _ = graph.get_state_space()
    rhs = A * x + B * sympy.Matrix(graph.inputs)
    # pyBondGraph names states p_<I name> / q_<C name>: p_I3 -> p_3.
    rename = {s: sympy.Symbol(s.name.replace("_I", "_").replace("_C", "_")) for s in x}
    return {rename[x[i]].name: rhs[i].xreplace(rename) for i in range(n_states)}


if __name__ == "__main__":
    raise SystemExit(_ladder.run(build_and_derive))
