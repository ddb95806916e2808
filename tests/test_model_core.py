"""The in-memory model and state-space containers, built programmatically."""
from __future__ import annotations

import numpy as np
import pytest
import sympy

from bondgraph import BondGraph, Element, ModelError, Parameter, StateSpaceModel
from bondgraph.model import make_bonds, resolve_parameter_values, symbol


def _params():
    R, rho, g = symbol("R"), symbol("rho"), symbol("g")
    return {
        "R": Parameter("R", R, sympy.Float(9.8e3), 9.8e3),
        "Rh": Parameter("Rh", symbol("Rh"), R / (rho * g), 1.0),
        "rho": Parameter("rho", rho, sympy.Float(1e3), 1e3),
        "g": Parameter("g", g, sympy.Float(9.8), 9.8),
    }


def test_derived_parameters_follow_overrides_in_any_order():
    values = resolve_parameter_values(_params(), {"R": 19.6e3})
    assert values[symbol("Rh")] == pytest.approx(2.0)
    assert resolve_parameter_values(_params())[symbol("Rh")] == pytest.approx(1.0)


def test_unknown_override_is_a_model_error():
    with pytest.raises(ModelError, match="unknown parameter"):
        resolve_parameter_values(_params(), {"nope": 1})


def test_graph_views_keep_file_order():
    els = [Element("U", "Se", sympy.Integer(1)), Element("j", "1"), Element("L", "I", symbol("L")),
           Element("C", "C", symbol("C")), Element("i", "Df")]
    bg = BondGraph("t", elements=els, bonds=make_bonds([("U", "j"), ("j", "L"), ("j", "C"), ("j", "i")]))
    assert [e.name for e in bg.storage_elements] == ["L", "C"]
    assert bg.inputs == ["U"] and bg.outputs == ["i"]
    assert bg.graph.number_of_edges() == 4
    assert [b.name for b in bg.bonds_of("j")] == ["b1", "b2", "b3", "b4"]
    assert bg.resolve_mode() == "default"


def test_bond_to_unknown_element_is_rejected():
    with pytest.raises(ModelError, match="unknown element 'X'"):
        BondGraph("t", elements=[Element("j", "0")], bonds=make_bonds([("j", "X")]))


def test_state_space_numeric_and_transfer_function():
    R, L = symbol("R"), symbol("L")
    params = {"R": Parameter("R", R, sympy.Integer(2), 2.0), "L": Parameter("L", L, sympy.Integer(4), 4.0)}
    ss = StateSpaceModel(A=sympy.Matrix([[-R / L]]), B=sympy.Matrix([[1]]), C=sympy.Matrix([[1 / L]]),
                         D=sympy.zeros(1, 1), states=["p_L"], inputs=["U"], outputs=["i"], mode="default",
                         parameters=params, input_values={"U": 3.0})
    A, B, C, D = ss.to_numpy()
    np.testing.assert_allclose(A, [[-0.5]])
    np.testing.assert_allclose(ss.to_numpy({"R": 8})[0], [[-2.0]])
    s = sympy.Symbol("s")
    assert sympy.simplify(ss.transfer_function(s)[0, 0] - 1 / (L * s + R)) == 0
    sys = ss.to_control()
    assert sys.state_labels == ["p_L"] and sys.output_labels == ["i"]
    np.testing.assert_allclose(ss.u0, [3.0])


def test_stage_functions_are_not_shadowed_by_their_modules():
    import importlib

    import bondgraph

    for mod in ("simulation", "validation", "scap", "derive", "loader"):
        importlib.import_module(f"bondgraph.{mod}")
    for name in ("simulate", "validate", "assign_causality", "derive_state_space", "load", "loads"):
        fn = getattr(bondgraph, name)
        assert callable(fn) and fn.__name__ == name, name


def test_causality_follows_bonds_replaced_after_construction():
    # SCAP reads the bond ends the constructor looked up; a bond list replaced
    # afterwards (or elements added) is looked up again, not read stale.
    from bondgraph import assign_causality

    els = [Element("U", "Se"), Element("j", "1"), Element("R1", "R"), Element("C1", "C")]
    m = BondGraph("t", elements=els, bonds=make_bonds([("U", "j"), ("j", "R1")]))
    assert assign_causality(m).strokes == {"b1": "j", "b2": "R1"}
    m.bonds = make_bonds([("U", "j"), ("j", "C1")])
    r = assign_causality(m)
    assert r.strokes == {"b1": "j", "b2": "C1"} and r.derivative == ["C1"]
    m.elements["C2"] = Element("C2", "C")
    m.bonds = make_bonds([("U", "j"), ("j", "C1"), ("j", "R1"), ("C2", "j")])
    fresh = BondGraph("t", elements=[*els, m.elements["C2"]], bonds=m.bonds)
    assert assign_causality(m).strokes == assign_causality(fresh).strokes


def test_make_elements_and_make_bonds_build_what_the_constructors_build():
    # make_elements / make_bonds build their objects in C-level passes
    # (tuple.__new__ over zipped columns): the same fields as Element(n, t) /
    # Bond(f"b{i+1}", t, h, i), the same type, identity semantics, frozen.
    import dataclasses
    import pickle

    from bondgraph.model import Bond, make_bonds, make_elements

    pairs = [("U", "Se"), ("j", "1"), ("C1", "C")] * 30
    made = make_elements(iter(pairs))
    for e, ref in zip(made, [Element(n, t) for n, t in pairs], strict=True):
        assert type(e) is Element and tuple(e) == tuple(ref) and repr(e) == repr(ref)
        assert (e.name, e.type, e.value, e.switch, e.law, e.pos) == (ref.name, ref.type, None,
                                                                    False, None, None)
    ends = [("U", "j"), ("j", "C1")] * 20
    bonds = make_bonds(iter(ends))
    for i, (b, (t, h)) in enumerate(zip(bonds, ends, strict=True)):
        ref = Bond(f"b{i + 1}", t, h, i)
        assert isinstance(b, Bond) and repr(b) == repr(ref) and b.name == f"b{i + 1}"
        assert (b.tail, b.head, b.index, b.location) == (t, h, i, ref.location)
        assert b != ref and b == b and len({b, ref}) == 2  # identity, as eq=False dataclasses
    e = made[0]
    with pytest.raises(dataclasses.FrozenInstanceError):
        e.name = "V"  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        bonds[0].tail = "V"  # type: ignore[misc]
    assert repr(pickle.loads(pickle.dumps(e))) == repr(e)
    assert repr(pickle.loads(pickle.dumps(bonds[0]))) == repr(bonds[0])
