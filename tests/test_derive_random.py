"""Random series-parallel RLC networks: derived transfer function = impedance calculus.

A voltage source U drives, through a source resistance Rs, a random
series-parallel network of R, L and C; the output is the source current.
Independently of any bond graph, i/U = 1/(Rs + Z(s)) with Z of a leaf R, sL,
1/(sC), sums in series and reciprocal sums in parallel. The networks contain
parallel capacitors and series inductors (derivative causality) and
resistor-only parallel branches behind Rs (algebraic loops); every bond that
is not the source's or the detector's is oriented at random, which must not
change the physics. Compared numerically at fixed complex frequencies.
"""
from __future__ import annotations

import numpy as np
import sympy
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bondgraph
from bondgraph import BondGraph, Bond, Element, Parameter
from bondgraph.model import symbol

S_POINTS = np.array([0.37 + 1.3j, 2.1 - 0.4j, -0.8 + 3.7j, 11.0 + 0.5j])

leaf = st.tuples(st.sampled_from(["R", "I", "C"]), st.integers(1, 9))
trees = st.recursive(
    leaf,
    lambda kids: st.tuples(st.sampled_from(["series", "parallel"]),
                           st.lists(kids, min_size=2, max_size=3)),
    max_leaves=9)


class _Builder:
    def __init__(self, flips):
        self.elements = [Element("U", "Se", sympy.Integer(1)), Element("top", "1"),
                         Element("Rs", "R", symbol("Rs")), Element("i", "Df")]
        self.params = {"Rs": Parameter("Rs", symbol("Rs"), sympy.Integer(2), 2.0)}
        self.pairs = [("U", "top"), ("i", None), ("top", "Rs")]
        self.flips = flips
        self.n = 0

    def name(self, prefix):
        self.n += 1
        return f"{prefix}{self.n}"

    def bond(self, parent, child):
        flip = self.flips.draw(st.booleans()) if self.flips is not None else False
        self.pairs.append((child, parent) if flip else (parent, child))

    def attach(self, node, parent, ptype):
        kind, payload = node
        if kind in ("R", "I", "C"):
            name = self.name(kind)
            self.params[name] = Parameter(name, symbol(name), sympy.Integer(payload),
                                          float(payload))
            self.elements.append(Element(name, kind, symbol(name)))
            self.bond(parent, name)
            return
        jtype = "1" if kind == "series" else "0"
        if jtype != ptype:
            j = self.name("j")
            self.elements.append(Element(j, jtype))
            self.bond(parent, j)
            parent = j
        for child in payload:
            self.attach(child, parent, jtype)

    def build(self, tree) -> BondGraph:
        self.attach(tree, "top", "1")
        pairs = [("top", "i") if p == ("i", None) else p for p in self.pairs]
        bonds = [Bond(f"b{k + 1}", t, h, k) for k, (t, h) in enumerate(pairs)]
        return BondGraph("sp_network", elements=self.elements, bonds=bonds,
                         parameters=self.params)


def impedance(node, s, num=float):
    kind, payload = node
    if kind in ("R", "I", "C"):
        payload = num(payload)
    if kind == "R":
        return payload
    if kind == "I":
        return s * payload
    if kind == "C":
        return 1 / (s * payload)
    zs = [impedance(child, s, num) for child in payload]
    return sum(zs) if kind == "series" else 1 / sum(1 / z for z in zs)


def frequency_response(ss, points):
    A, B, C, D = ss.to_numpy()
    n = A.shape[0]
    return np.array([(C @ np.linalg.solve(s * np.eye(n) - A, B) + D)[0, 0] if n else D[0, 0]
                     for s in points])


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tree=trees, flips=st.data())
def test_random_series_parallel_network_matches_impedances(tree, flips):
    model = _Builder(flips).build(tree)
    causality = bondgraph.assign_causality(model)
    assert causality.ok, causality.diagnostics
    expected = np.array([1 / (2 + impedance(tree, s)) for s in S_POINTS])
    for kind in ("energy", "coenergy"):
        ss = bondgraph.derive_state_space(model, states=kind, causality=causality)
        assert len(ss.states) == len(causality.states)
        got = frequency_response(ss, S_POINTS)
        np.testing.assert_allclose(got, expected, rtol=1e-8, atol=1e-12)


@settings(max_examples=15, deadline=None)
@given(tree=trees)
def test_random_network_symbolic_transfer_function(tree):
    # Symbolically too, on small networks: G(s) - 1/(Rs + Z(s)) cancels to zero.
    model = _Builder(None).build(tree)
    ss = bondgraph.derive_state_space(model, states="coenergy")
    s = sympy.Symbol("s")
    subs = {p.symbol: p.expr for p in model.parameters.values()}
    G = ss.transfer_function(s)[0, 0].xreplace(subs)
    Z = impedance(tree, s, sympy.Integer)
    assert sympy.cancel(G - 1 / (2 + Z)) == 0
