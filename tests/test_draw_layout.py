"""Geometry of :func:`bondgraph.layout.bond_graph_layout`, without rendering.

Properties checked on the paper's model and on random tree-shaped bond graphs
(hypothesis): label boxes pairwise disjoint, bonds never cross, and no bond
runs through the label of an element it does not touch.
"""
from __future__ import annotations

import itertools

import pytest
from hypothesis import given, settings, strategies as st

from bondgraph.layout import bond_graph_layout, element_box_size, label_size
from bondgraph.model import BondGraph, Element, Mode, make_bonds

PAPER_ELEMENTS = [("U", "Se"), ("j_el", "1"), ("Ra", "R"), ("La", "I"), ("motor", "GY"),
                  ("j_mech", "1"), ("J", "I"), ("fr", "R"), ("pump", "TF"), ("j_hyd", "0"),
                  ("tank", "C"), ("valve", "1"), ("Rh", "R"), ("i", "Df"), ("omega", "Df"),
                  ("l", "De")]
PAPER_BONDS = [("U", "j_el"), ("j_el", "La"), ("j_el", "Ra"), ("j_el", "motor"),
               ("motor", "j_mech"), ("j_mech", "J"), ("j_mech", "fr"), ("j_mech", "pump"),
               ("pump", "j_hyd"), ("j_hyd", "tank"), ("j_hyd", "valve"), ("valve", "Rh"),
               ("j_el", "i"), ("j_mech", "omega"), ("j_hyd", "l")]


def paper_model() -> BondGraph:
    """The model of models/dc_motor_pump_tank.yaml, built without the loader."""
    els = [Element(n, t, switch=(n == "valve")) for n, t in PAPER_ELEMENTS]
    return BondGraph("dc_motor_pump_tank", els, make_bonds(PAPER_BONDS),
                     modes=[Mode("closed", ("valve",)), Mode("open")])


# -- geometry helpers -------------------------------------------------------
def boxes_of(model, lay):
    out = {}
    for n, e in model.elements.items():
        w, h = element_box_size(e)
        x, y = lay.pos[n]
        out[n] = (x - w / 2, y - h / 2, x + w / 2, y + h / 2)
    return out


def boxes_overlap(a, b, tol=1e-9) -> bool:
    return a[0] < b[2] - tol and b[0] < a[2] - tol and a[1] < b[3] - tol and b[1] < a[3] - tol


def _orient(p, q, r) -> float:
    return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])


def segments_cross(p1, p2, q1, q2, eps=1e-9) -> bool:
    """Proper crossing or collinear overlap of two segments (touching ends excluded)."""
    d1, d2 = _orient(q1, q2, p1), _orient(q1, q2, p2)
    d3, d4 = _orient(p1, p2, q1), _orient(p1, p2, q2)
    if ((d1 > eps and d2 < -eps) or (d1 < -eps and d2 > eps)) and \
       ((d3 > eps and d4 < -eps) or (d3 < -eps and d4 > eps)):
        return True
    if abs(d1) <= eps and abs(d2) <= eps:  # collinear: overlapping beyond a point?
        axis = 0 if abs(p2[0] - p1[0]) >= abs(p2[1] - p1[1]) else 1
        lo1, hi1 = sorted((p1[axis], p2[axis]))
        lo2, hi2 = sorted((q1[axis], q2[axis]))
        return min(hi1, hi2) - max(lo1, lo2) > eps
    return False


def segment_hits_box(p, q, box, steps=200) -> bool:
    """Does segment pq pass through the interior of box? (dense sampling is plenty here)"""
    for k in range(steps + 1):
        t = k / steps
        x, y = p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])
        if box[0] < x < box[2] and box[1] < y < box[3]:
            return True
    return False


def assert_readable(model, lay, *, chords_too=False):
    boxes = boxes_of(model, lay)
    for a, b in itertools.combinations(model.elements, 2):
        assert not boxes_overlap(boxes[a], boxes[b]), f"labels of {a} and {b} overlap"
    segs = [(bd, lay.pos[bd.tail], lay.pos[bd.head]) for bd in model.bonds]
    extra = set() if chords_too else set(lay.extra_bonds)
    for (b1, p1, p2), (b2, q1, q2) in itertools.combinations(segs, 2):
        if b1.name in extra or b2.name in extra:
            continue
        assert not segments_cross(p1, p2, q1, q2), f"bonds {b1.name} and {b2.name} cross"
    for bd, p, q in segs:
        if bd.name in extra:
            continue
        for n, box in boxes.items():
            if n not in (bd.tail, bd.head):
                assert not segment_hits_box(p, q, box), f"bond {bd.name} runs through {n}"


# -- the paper's model ------------------------------------------------------
def test_paper_model_spine_reads_source_to_load():
    m = paper_model()
    lay = bond_graph_layout(m)
    assert lay.spines == (("U", "j_el", "motor", "j_mech", "pump", "j_hyd", "valve", "Rh"),)
    xs = [lay.pos[n][0] for n in lay.spines[0]]
    assert xs == sorted(xs) and len(set(xs)) == len(xs)
    assert all(lay.pos[n][1] == 0 for n in lay.spines[0])
    assert lay.pos["U"] == (0.0, 0.0)
    assert lay.extra_bonds == ()


def test_paper_model_one_ports_around_their_junction():
    lay = bond_graph_layout(paper_model())
    # Storage up, resistors down, detectors to the lighter side.
    assert lay.pos["La"][1] > 0 and lay.pos["J"][1] > 0 and lay.pos["tank"][1] > 0
    assert lay.pos["Ra"][1] < 0 and lay.pos["fr"][1] < 0
    assert lay.pos["l"][1] < 0  # j_hyd: tank is up, so the level sensor goes down
    for leaf, junction in [("La", "j_el"), ("Ra", "j_el"), ("i", "j_el"), ("J", "j_mech"),
                           ("fr", "j_mech"), ("omega", "j_mech"), ("tank", "j_hyd"),
                           ("l", "j_hyd")]:
        assert lay.parent[leaf] == junction
        assert abs(lay.pos[leaf][0] - lay.pos[junction][0]) < 1.0


def test_paper_model_is_readable():
    m = paper_model()
    assert_readable(m, bond_graph_layout(m))


def test_label_size_grows_with_text():
    w1, h1 = label_size("R:R")
    w2, h2 = label_size("R:a_much_longer_name")
    assert 0 < w1 < w2 and h1 == pytest.approx(h2)
    assert label_size("1", 22)[0] == pytest.approx(2 * label_size("1", 11)[0], rel=0.02)


# -- hints, cycles, several parts ----------------------------------------------
def _with_pos(model, hints):
    els = [Element(e.name, e.type, switch=e.switch, pos=hints.get(e.name))
           for e in model.elements.values()]
    return BondGraph(model.name, els, model.bonds, modes=list(model.modes.values()))


def test_hint_moves_element_and_what_hangs_from_it():
    m = paper_model()
    auto = bond_graph_layout(m).pos
    hinted = bond_graph_layout(_with_pos(m, {"j_hyd": (20.0, 5.0)}))
    assert hinted.pos["j_hyd"] == (20.0, 5.0)
    dx, dy = 20.0 - auto["j_hyd"][0], 5.0 - auto["j_hyd"][1]
    for n in ("tank", "l", "valve", "Rh"):  # hanging from j_hyd or to its right
        assert hinted.pos[n] == pytest.approx((auto[n][0] + dx, auto[n][1] + dy))
    for n in ("U", "j_el", "La", "pump"):
        assert hinted.pos[n] == auto[n]
    # Hints can be switched off.
    assert bond_graph_layout(_with_pos(m, {"j_hyd": (20.0, 5.0)}), hints=False).pos == auto


def test_every_element_hinted_is_placed_exactly():
    m = paper_model()
    hints = {n: (float(i), float(i % 3)) for i, n in enumerate(m.elements)}
    lay = bond_graph_layout(_with_pos(m, hints))
    assert lay.pos == hints


def test_cycle_bonds_are_reported_as_extra():
    # A Wheatstone-like bridge: two 0-junctions joined through two 1-junctions.
    names = [("S", "Se"), ("a", "0"), ("b", "0"), ("p", "1"), ("q", "1"), ("R1", "R"),
             ("R2", "R"), ("C1", "C")]
    bonds = [("S", "a"), ("a", "p"), ("a", "q"), ("p", "b"), ("q", "b"), ("p", "R1"),
             ("q", "R2"), ("b", "C1")]
    m = BondGraph("bridge", [Element(n, t) for n, t in names], make_bonds(bonds))
    lay = bond_graph_layout(m)
    assert len(lay.extra_bonds) == len(m.bonds) - (len(m.elements) - 1) == 1
    assert set(lay.pos) == set(m.elements)
    # The chord runs below the spine; what hung there between its ends moves up.
    assert_readable(m, lay, chords_too=True)


@pytest.mark.parametrize("names,bonds", [
    # Triangle of junctions: a chord between two spine nodes.
    ([("S", "Se"), ("a", "0"), ("b", "1"), ("c", "0"), ("R1", "R"), ("C1", "C"), ("C2", "C")],
     [("S", "a"), ("a", "b"), ("b", "c"), ("a", "c"), ("b", "R1"), ("c", "C1"), ("a", "C2")]),
    # Two parallel branches over disjoint stretches of a long chain.
    ([("S", "Se")] + [(f"j{k}", "01"[k % 2]) for k in range(8)]
     + [("p", "1"), ("q", "1"), ("Rp", "R"), ("Rq", "R"), ("Ik", "I"), ("L", "R")],
     [("S", "j0")] + [(f"j{k}", f"j{k + 1}") for k in range(7)]
     + [("j0", "p"), ("p", "j2"), ("j4", "q"), ("q", "j6"), ("p", "Rp"), ("q", "Rq"),
        ("j1", "Ik"), ("j7", "L")]),
])
def test_simple_cycles_are_drawn_without_crossings(names, bonds):
    m = BondGraph("cyclic", [Element(n, t) for n, t in names], make_bonds(bonds))
    lay = bond_graph_layout(m)
    assert lay.extra_bonds
    assert_readable(m, lay, chords_too=True)


def test_unconnected_parts_are_stacked_without_overlap():
    names = [("S1", "Se"), ("j1", "1"), ("R1", "R"), ("S2", "Sf"), ("j2", "0"), ("C2", "C"),
             ("lonely", "R")]
    bonds = [("S1", "j1"), ("j1", "R1"), ("S2", "j2"), ("j2", "C2")]
    m = BondGraph("parts", [Element(n, t) for n, t in names], make_bonds(bonds))
    lay = bond_graph_layout(m)
    assert len(lay.spines) == 3
    assert lay.spines[2] == ("lonely",)
    tops = [max(lay.pos[n][1] for n in sp) for sp in lay.spines]
    assert tops == sorted(tops, reverse=True)
    assert_readable(m, lay)


def test_layout_of_a_long_chain_is_linear_and_flat():
    n = 400
    names = [("S", "Se")] + [(f"j{k}", "01"[k % 2]) for k in range(n)] + [("L", "R")]
    bonds = [("S", "j0")] + [(f"j{k}", f"j{k + 1}") for k in range(n - 1)] + [(f"j{n - 1}", "L")]
    m = BondGraph("chain", [Element(a, t) for a, t in names], make_bonds(bonds))
    lay = bond_graph_layout(m)
    assert lay.spines[0][0] == "S" and lay.spines[0][-1] == "L"
    assert {y for _, y in lay.pos.values()} == {0.0}


# -- random tree-shaped bond graphs -------------------------------------------
ONE_PORTS = ["R", "C", "I", "Se", "Sf", "Df", "De"]


@st.composite
def tree_bond_graphs(draw):
    n_core = draw(st.integers(1, 9))
    core_types = draw(st.lists(st.sampled_from(["0", "1", "0", "1", "TF", "GY"]),
                               min_size=n_core, max_size=n_core))
    elements = []
    bonds = []
    for k, t in enumerate(core_types):
        elements.append(Element(f"j{k}", t, switch=t in "01" and draw(st.booleans())))
        if k:
            parent = draw(st.integers(0, k - 1))
            pair = (f"j{parent}", f"j{k}")
            bonds.append(pair if draw(st.booleans()) else pair[::-1])
    n_leaf = draw(st.integers(0, 14))
    for k in range(n_leaf):
        t = draw(st.sampled_from(ONE_PORTS))
        name = "x" * draw(st.integers(0, 9)) + f"e{k}"
        elements.append(Element(name, t))
        host = f"j{draw(st.integers(0, n_core - 1))}"
        bonds.append((host, name) if draw(st.booleans()) else (name, host))
    return BondGraph("random", elements, make_bonds(bonds))


@settings(max_examples=60, deadline=None)
@given(tree_bond_graphs())
def test_random_trees_are_readable(model):
    lay = bond_graph_layout(model)
    assert lay.extra_bonds == ()
    assert set(lay.pos) == set(model.elements)
    assert_readable(model, lay)
