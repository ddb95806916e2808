"""SCAP's preferred causality avoids a non-invertible law where the graph allows (issue 12).

A flow source feeds a 0-junction holding two resistors: one of them must give
the effort (resistance causality), the other receives it. ``Rb``'s law
``f = Kb*sqrt(abs(e))`` cannot be solved for ``e``; ``Ra``'s ``f = Ka*e**3``
can. Whatever the order the elements are written in, ``Rb`` keeps conductance
causality and ``Ra`` is inverted: no C301 (before, written Ra first, Ra took
its own preference and Rb was forced into the causality it cannot give).
"""
from __future__ import annotations

import pytest

import bondgraph

_R = {"a": '  Ra: {type: R, law: "f = Ka*e**3"}',
      "b": '  Rb: {type: R, law: "f = Kb*sqrt(abs(e))"}'}


def _model(order: str, ra: str | None = None) -> bondgraph.BondGraph:
    els = dict(_R)
    if ra is not None:
        els["a"] = f'  Ra: {{type: R, law: "{ra}"}}'
    text = ("format: hybond/1\nname: p\nparameters: {Ka: 0.5, Kb: 0.7}\nsignals: [w]\n"
            "elements:\n  P: {type: MSf, value: w}\n  j: {type: \"0\"}\n"
            + "\n".join(els[c] for c in order)
            + "\n  p: {type: De}\nbonds: [P -> j, j -> Ra, j -> Rb, j -> p]\n")
    return bondgraph.loads(text, file="pref.yaml")


@pytest.mark.parametrize("order", ["ab", "ba"])
def test_the_non_invertible_law_keeps_its_causality(order):
    m = _model(order)
    r = bondgraph.assign_causality(m)
    # the two resistors close an algebraic loop (C202, a warning), but no C301
    assert r.ok and [d.code for d in r.diagnostics] == ["C202"]
    assert r.strokes[next(b.name for b in m.bonds if b.head == "Rb")] == "Rb"
    # Ra is the one inverted: it gives the junction's effort (stroke away from it)
    assert r.strokes[next(b.name for b in m.bonds if b.head == "Ra")] == "j"


def test_c301_when_the_graph_leaves_no_choice():
    # both laws non-invertible: one resistor must take the effort, C301 names it
    m = _model("ab", ra="f = Ka*sqrt(abs(e))")
    r = bondgraph.assign_causality(m)
    assert not r.ok
    assert [d.elements for d in r.diagnostics if d.code == "C301"] == [("Rb",)]
