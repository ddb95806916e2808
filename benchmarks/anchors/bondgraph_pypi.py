"""Anchor adapter: ``bondgraph`` 0.2.0 (PyPI, K. Linderhed), in its own venv.

Builds the N-stage RLC ladder with the package's documented API (``Bond``,
``BondGraph.add``, ``JunctionEqualFlow``/``JunctionEqualEffort``, ``Element_*``)
and derives the state equations with ``BondGraph.get_state_equations()``, the
package's only derivation path (README, "Usage").  Run it with
``SYMPY_CACHE_SIZE=100000``: the package spends its time in repeated
``xreplace`` passes whose results sympy's (default 1000-entry) cache would
otherwise evict.

(This file is not called ``bondgraph.py``: the script's folder comes first on
``sys.path`` and the file would shadow the package it measures.)

Usage: ``python bondgraph_pypi.py N [--show]``; prints one JSON line (see
``_ladder.run``).
"""

from sympy import Symbol

from bondgraph.core import Bond, BondGraph
from bondgraph.elements import Element_C, Element_I, Element_R, Source_effort
from bondgraph.junctions import JunctionEqualEffort, JunctionEqualFlow

import _ladder


def build_and_derive(n):
    graph = BondGraph()
    upstream = Source_effort("Se", Symbol("u"))
    for k in range(1, n + 1):
        L, R, C, p, q = (Symbol(s) for s in _ladder.names(k))
        one = JunctionEqualFlow(f"one_{k}")
        zero = JunctionEqualEffort(f"zero_{k}")
        graph.add(Bond(upstream, one))
        graph.add(Bond(one, Element_I(f"I_{k}", L, p)))
        graph.add(Bond(one, Element_R(f"R_{k}", R)))
        graph.add(Bond(one, zero))
        graph.add(Bond(zero, Element_C(f"C_{k}", C, q)))
        upstream = zero
    return {state.name: rhs for state, rhs in graph.get_state_equations().items()}


if __name__ == "__main__":
    raise SystemExit(_ladder.run(build_and_derive))
