"""Property: random valid bond graphs written as YAML load back exactly.

Random tree-shaped networks of junctions carrying one-ports, two-ports and
detectors are generated together with their YAML text (written here by an
independent, minimal writer). Loading must reproduce every element, value,
bond and parameter; removing one bond from a valid file must produce exactly
the port-count problem of the elements it joined.
"""
from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

import bondgraph
from bondgraph import ModelError

ONE_PORTS = ["R", "C", "I", "Se", "Sf"]


@st.composite
def networks(draw):
    """(yaml_text, elements {name: (type, value)}, bonds [(tail, head)], parameters)."""
    n_junctions = draw(st.integers(1, 6))
    elements: dict[str, tuple[str, object]] = {}
    bonds: list[tuple[str, str]] = []
    params = {f"p{i}": draw(st.floats(0.01, 100, allow_nan=False)) for i in range(3)}
    junctions = []
    for k in range(n_junctions):
        name = f"j{k}"
        jtype = draw(st.sampled_from(["0", "1"]))
        elements[name] = (jtype, None)
        if junctions:
            parent = draw(st.sampled_from(junctions))
            if draw(st.booleans()):
                # through a two-port
                tp = f"t{k}"
                elements[tp] = (draw(st.sampled_from(["TF", "GY"])), "p0")
                bonds += [(parent, tp), (tp, name)]
            else:
                bonds.append((parent, name) if draw(st.booleans()) else (name, parent))
        junctions.append(name)
        for m in range(draw(st.integers(1, 3))):
            el = f"e{k}_{m}"
            etype = draw(st.sampled_from(ONE_PORTS))
            value = draw(st.one_of(st.sampled_from(sorted(params)),
                                   st.floats(0.001, 1000, allow_nan=False)))
            if etype in ("Se", "Sf") and draw(st.booleans()):
                value = None
            elements[el] = (etype, value)
            bonds.append((el, name) if etype in ("Se", "Sf") else (name, el))
        if draw(st.booleans()):
            d = f"y{k}"
            elements[d] = ("De" if jtype == "0" else "Df", None)
            bonds.append((name, d))
    order = draw(st.permutations(list(range(len(bonds)))))
    bonds = [bonds[i] for i in order]
    lines = ["format: hybond/1", "name: random", "parameters:"]
    lines += [f"  {k}: {v!r}" for k, v in params.items()]
    lines.append("elements:")
    for name, (etype, value) in elements.items():
        entry = f"type: {etype!r}" if etype in ("0", "1") else f"type: {etype}"
        if value is not None:
            entry += f", value: {value!r}" if isinstance(value, float) else f", value: {value}"
        lines.append(f"  {name}: {{{entry}}}")
    lines.append("bonds:")
    lines += [f"  - {t} -> {h}" for t, h in bonds]
    return "\n".join(lines) + "\n", elements, bonds, params


@settings(max_examples=80, deadline=None)
@given(networks())
def test_random_networks_round_trip(net):
    text, elements, bonds, params = net
    m = bondgraph.loads(text)
    assert list(m.elements) == list(elements)
    assert [(b.tail, b.head) for b in m.bonds] == bonds
    assert [b.name for b in m.bonds] == [f"b{i + 1}" for i in range(len(bonds))]
    for name, (etype, value) in elements.items():
        e = m.elements[name]
        assert e.type == etype
        if value is None:
            assert e.value is None
        elif isinstance(value, str):
            assert e.value == m.parameters[value].symbol
        elif etype in ("Se", "Sf"):
            assert float(e.value) == value
        else:  # literal -> implicit parameter named after the element
            p = m.parameters[e.value.name]
            assert p.implicit and p.value == value and p.name == name
    for k, v in params.items():
        assert m.parameters[k].value == v and not m.parameters[k].implicit
    assert bondgraph.validate(m) == []
    assert m.outputs == [n for n, (t, _) in elements.items() if t in ("De", "Df")]
    assert [e.name for e in m.storage_elements] == [
        n for n, (t, _) in elements.items() if t in ("C", "I")]
    assert all(math.isfinite(p.value) for p in m.parameters.values())


@settings(max_examples=60, deadline=None)
@given(networks(), st.data())
def test_removing_a_bond_reports_the_ports_it_leaves_open(net, data):
    text, elements, bonds, _ = net
    k = data.draw(st.integers(0, len(bonds) - 1))
    tail, head = bonds[k]
    lines = text.splitlines()
    lines.remove(f"  - {tail} -> {head}")
    try:
        bondgraph.loads("\n".join(lines) + "\n")
    except ModelError as exc:
        got = {(p.code, p.location.line) for p in exc.problems}
    else:
        got = set()
    expected = set()
    names = list(elements)
    for end in (tail, head):
        etype = elements[end][0]
        remaining = sum(end in b for i, b in enumerate(bonds) if i != k)
        line = 8 + names.index(end)  # format, name, parameters: + 3, elements:
        if etype in ("TF", "GY"):
            expected.add(("M311", line))
        elif etype in ("0", "1"):
            if remaining == 0:
                expected.add(("M313", line))
        else:
            expected.add(("M310", line))
    assert got == expected
