"""Property tests of SCAP on random series-parallel bond graphs.

The reference is independent of the work-list algorithm: an exhaustive search
over every stroke assignment of small graphs, checked against the causal
constraints written out directly (junctions, two-ports, sources, off switches).
"""
from __future__ import annotations

import itertools

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bondgraph import BondGraph, Element, Mode, assign_causality
from bondgraph.model import make_bonds

ONE_PORTS = ["Se", "Sf", "R", "R", "C", "I", "MSe", "MSf"]
HARD = {"C101", "C102", "C103", "C104", "C105", "C106", "C107", "C108"}


@st.composite
def networks(draw, max_junctions=5, max_ports=3, loops=False):
    """A tree of 0/1 junctions (joined directly or through a TF/GY) with one-ports,
    random bond directions, detectors and maybe a switched junction off; with
    ``loops``, extra junction-to-junction bonds close loops of the junction structure."""
    elements: list[Element] = []
    pairs: list[tuple[str, str]] = []

    def bond(a, b):
        pairs.append((a, b) if draw(st.booleans()) else (b, a))

    nj = draw(st.integers(1, max_junctions))
    junctions = []
    for k in range(nj):
        name = f"j{k}"
        switch = draw(st.integers(0, 5)) == 0
        elements.append(Element(name, draw(st.sampled_from(["0", "1"])), switch=switch))
        junctions.append(name)
        if k:
            parent = draw(st.sampled_from(junctions[:-1]))
            link = draw(st.sampled_from(["bond", "bond", "TF", "GY"]))
            if link == "bond":
                bond(parent, name)
            else:
                tp = f"{link.lower()}{k}"
                elements.append(Element(tp, link))
                bond(parent, tp)
                bond(tp, name)
        for p in range(draw(st.integers(0 if k else 1, max_ports))):
            kind = draw(st.sampled_from(ONE_PORTS))
            pname = f"{kind.lower()}{k}_{p}"
            elements.append(Element(pname, kind))
            bond(name, pname)
        if draw(st.integers(0, 3)) == 0:
            d = f"d{k}"
            elements.append(Element(d, draw(st.sampled_from(["De", "Df"]))))
            pairs.append((name, d))
    if loops and nj > 1:
        for _ in range(draw(st.integers(0, 2))):
            a, b = draw(st.lists(st.sampled_from(junctions), min_size=2, max_size=2, unique=True))
            bond(a, b)
    switches = [e.name for e in elements if e.switch]
    off = tuple(draw(st.lists(st.sampled_from(switches), unique=True))) if switches else ()
    return BondGraph("random", elements, make_bonds(pairs), modes=[Mode("m", off)])


def origin(model: BondGraph, bond, element: str) -> str:
    """The element beyond ``bond`` seen from ``element``, through TF/GY chains."""
    seen = {element}
    src = bond.other(element)
    while model.elements[src].type in ("TF", "GY") and src not in seen:
        seen.add(src)
        (bond,) = [b for b in model.bonds_of(src) if b is not bond]
        src = bond.other(src)
    return src


def satisfied(model: BondGraph, strokes: dict[str, str], off: frozenset[str]) -> bool:
    """The hard causal constraints, written out independently of scap.py.

    Off switched junctions impose zeros, so where only they compete for a
    variable (two of them side by side, or several on one junction) the
    values agree (0 = 0) and the constraint is waived.
    """
    for e in model.elements.values():
        bonds = [b for b in model.bonds_of(e.name)
                 if model.elements[b.other(e.name)].type not in ("De", "Df")]
        if e.name in off:
            bonds = [b for b in bonds if origin(model, b, e.name) not in off]
        at = sum(strokes[b.name] == e.name for b in bonds)
        # bonds imposing the junction's common variable, and from where
        strong = [b for b in bonds if (strokes[b.name] == e.name) == (e.type == "0")]
        only_zeros = len(strong) > 1 and all(origin(model, b, e.name) in off for b in strong)
        if e.type in ("Se", "MSe") or (e.type == "0" and e.name in off):
            ok = at == 0
        elif e.type in ("Sf", "MSf") or (e.type == "1" and e.name in off):
            ok = at == len(bonds)
        elif e.type == "0":
            ok = at == 1 or only_zeros
        elif e.type == "1":
            ok = at == len(bonds) - 1 or only_zeros
        elif e.type == "TF":
            ok = at == 1
        elif e.type == "GY":
            ok = at in (0, 2)
        else:
            ok = True
        if not ok:
            return False
    return True


def integral_count(model: BondGraph, strokes: dict[str, str]) -> int:
    n = 0
    for e in model.storage_elements:
        (b,) = model.bonds_of(e.name)
        n += (strokes[b.name] == e.name) == (e.type == "I")
    return n


def power_bonds(model: BondGraph):
    return [b for b in model.bonds
            if model.elements[b.tail].type not in ("De", "Df")
            and model.elements[b.head].type not in ("De", "Df")]


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(networks(max_junctions=6, max_ports=3, loops=True))
def test_no_error_means_every_constraint_holds(model):
    r = assign_causality(model, "m")
    # every bond gets exactly one stroke, at one of its ends, whatever the errors
    assert set(r.strokes) == {b.name for b in model.bonds}
    for b in model.bonds:
        assert r.strokes[b.name] in (b.tail, b.head)
    assert sorted(r.states + r.derivative) == sorted(e.name for e in model.storage_elements)
    hard = [d for d in r.diagnostics if d.code in HARD]
    assert r.ok == (not hard)
    if r.ok:
        assert satisfied(model, r.strokes, r.off)
        assert integral_count(model, r.strokes) == len(r.states)
    else:
        assert not satisfied(model, r.strokes, r.off)
    for d in r.diagnostics:
        assert d.elements and all(n in model.elements for n in d.elements)
        assert all(any(b.name == n for b in model.bonds) for n in d.bonds)
        assert d.hint and d.message


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(networks(max_junctions=4, max_ports=2))
def test_against_exhaustive_search(model):
    bonds = power_bonds(model)
    if len(bonds) > 11:
        return
    r = assign_causality(model, "m")
    valid = []
    for choice in itertools.product((0, 1), repeat=len(bonds)):
        strokes = dict(r.strokes)
        strokes.update({b.name: (b.head if c else b.tail) for b, c in zip(bonds, choice)})
        if satisfied(model, strokes, r.off):
            valid.append(integral_count(model, strokes))
    # On a tree, SCAP finds a causal assignment whenever one exists ...
    assert r.ok == bool(valid)
    if valid:
        # ... and its greedy integral preference gets the most states possible.
        assert len(r.states) == max(valid)
        # Derivative causality is reported exactly for the storage it leaves out.
        assert {d.elements[0] for d in r.diagnostics if d.code == "C201"} == set(r.derivative)


@settings(max_examples=200, deadline=None)
@given(networks(max_junctions=6, max_ports=3, loops=True))
def test_loops_only_after_arbitrary_choices(model):
    """With causality forced everywhere, the signal graph has no zero-order cycle."""
    from bondgraph.causal_paths import CausalGraph
    from bondgraph.scap import _Scap

    s = _Scap(model, model.off_junctions("m"))
    s.run()
    comps = CausalGraph(s.inc, s.st, s.types, s.off, s.tail, s.head).components()
    if not s.arbitrary:
        assert comps == []
    r = assign_causality(model, "m")
    assert bool(r.algebraic_loops) == bool(comps and s.arbitrary)
    assert len(r.algebraic_loops) <= len(comps)


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(networks(max_junctions=5, max_ports=3, loops=True))
def test_strokes_view_is_the_dict_of_the_positions(model):
    # assign_causality returns the strokes as a Strokes view built on first
    # read: its length before the read is the dict's, the dict has one entry
    # per bond with its stroke set, power bonds in bond order then detector
    # bonds, each naming an end of its bond.
    r = assign_causality(model, "m")
    n = len(r.strokes)
    d = r.strokes.copy()
    assert type(d) is dict and n == len(d) == len(r.strokes) == len(model.bonds)
    power = {b.name for b in power_bonds(model)}
    order = [b.name for b in model.bonds if b.name in power] + \
        [b.name for b in model.bonds if b.name not in power]
    assert list(d) == order
    assert all(d[b.name] in (b.tail, b.head) for b in model.bonds)
    assert r.strokes == d and d == r.strokes and dict(r.strokes.items()) == d
