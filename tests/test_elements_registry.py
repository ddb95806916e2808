"""The element registry: each type declared once, read by every stage.

A test-only type (a conductance ``G``: ``f = G e``) is registered by one
declaration and then loaded, validated, accepted by the schema, given
causality, derived, re-initialised, simulated and drawn, without touching
any other module.
"""
from __future__ import annotations

import json

import jsonschema
import numpy as np
import pytest
import sympy

import bondgraph
from bondgraph import elements
from bondgraph.elements import ElementType, element_type, register, unregister
from bondgraph.reinit import storage_constraints
from bondgraph.schema import load_schema, shipped_schema_text
from bondgraph.yamlio import load_yaml


def test_shipped_schema_is_the_registry():
    shipped = json.loads(shipped_schema_text())
    assert shipped["$defs"]["element"] == elements.element_schema()
    assert shipped == load_schema(), "regenerate the schema file: python -m bondgraph.schema"


def test_builtin_declarations_are_consistent():
    for spec in elements.registered():
        if spec.category == "storage":
            assert spec.storage is not None and spec.preferred == "integral"
            assert spec.preferred_at == spec.storage.integral_at
        if spec.category == "source":
            assert spec.imposes in ("effort", "flow") and spec.ports == "one"
        if spec.category == "junction":
            assert spec.off_causality is not None
        if spec.category == "detector":
            assert spec.detects in elements.names_in("junction")
    assert set(elements.BUILTIN_TYPES) == set(bondgraph.model.ELEMENT_TYPES)


def test_declarations_are_checked():
    with pytest.raises(ValueError, match="ports"):
        ElementType("X", category="resistor", title="x", ports="three", causality="free",
                    value="required", law=lambda ctx, el, bonds: None)
    with pytest.raises(ValueError, match="already registered"):
        register(element_type("R"))


# -- a new type by one declaration ------------------------------------------------


def _g_law(ctx, el, bonds):
    """Conductance: inward flow = G e (conductance causality), else e = f_in / G."""
    b = elements.one_bond(el, bonds)
    g = elements.parameter_value(el, ctx.params)
    s = sympy.S.One if b.head == el.name else sympy.S.NegativeOne
    if ctx.stroke(b, el):
        ctx.define(("f", b.name), {("e", b.name): s * g}, el)
    else:
        ctx.define(("e", b.name), {("f", b.name): s / elements.nonzero(el, g, "e = f/G")}, el)


def _g_rows(ctx, el, bonds):
    b = bonds[0]
    s = 1.0 if b.head == el.name else -1.0
    ctx.eq({ctx.F(b): s, ctx.E(b): -ctx.val(el)})


@pytest.fixture
def conductance():
    spec = register(ElementType(
        "G", category="resistor", title="conductance f = G e", ports="one", causality="free",
        value="required", parametric=True, law=_g_law, preferred="resistance",
        preferred_at=True, edges=elements.element_type("R").edges, constraints=_g_rows,
        side=-1))
    yield spec
    unregister("G")


def _rc(kind: str, value: str) -> str:
    return f"""format: hybond/1
name: rc_{kind}
parameters: {{Ra: 2.0, Ga: 0.5, Ca: 1e-2, Cb: 3e-2}}
elements:
  U:  {{type: Se, value: 1}}
  j:  {{type: "1"}}
  Rx: {{type: {kind}, value: {value}}}
  j0: {{type: "1", switch: true}}
  C1: {{type: C, value: Ca}}
  C2: {{type: C, value: Cb}}
  v:  {{type: De}}
  k:  {{type: "0"}}
bonds: [U -> j, j -> Rx, j -> k, k -> C1, k -> j0, j0 -> C2, k -> v]
modes:
  a: {{}}
  b: {{off: [j0]}}
automaton:
  initial: b
  transitions:
    - {{from: b, to: a, when: "v >= 0.5"}}
"""


def test_new_type_every_stage(conductance, tmp_path):
    text = _rc("G", "Ga")
    m = bondgraph.loads(text, file="g.yaml")
    assert m.elements["Rx"].category == "resistor"
    assert bondgraph.validate(m) == []
    # The schema printed knows the new type.
    v = jsonschema.Draft202012Validator(load_schema())
    assert list(v.iter_errors(load_yaml(text))) == []
    # Causality: the declared preference (conductance causality) is used when free.
    r = bondgraph.assign_causality(m, "a")
    assert r.ok and r.states == ["C1"] and r.derivative == ["C2"]
    ref = bondgraph.loads(_rc("R", "Ra"))
    vals_g, vals_r = m.parameter_values(), ref.parameter_values()
    for mode in ("a", "b"):
        ss = bondgraph.derive_state_space(m, mode)
        ss_r = bondgraph.derive_state_space(ref, mode)
        for M, Mr in zip((ss.A, ss.B, ss.C, ss.D), (ss_r.A, ss_r.B, ss_r.C, ss_r.D)):
            a = np.array(M.xreplace(vals_g), dtype=float)
            b = np.array(Mr.xreplace(vals_r), dtype=float)
            np.testing.assert_allclose(a, b, rtol=1e-12)
        # Re-initialisation rows agree with the R model's.
        K, L = storage_constraints(m, m.off_junctions(mode), vals_g, m.inputs)
        Kr, Lr = storage_constraints(ref, ref.off_junctions(mode), vals_r, ref.inputs)
        np.testing.assert_allclose(np.abs(K), np.abs(Kr), atol=1e-12)
    # Simulation through the switch (re-initialisation at the junction that closes).
    tr = bondgraph.simulate(m, 0.5, 1e-3)
    tr_r = bondgraph.simulate(ref, 0.5, 1e-3)
    np.testing.assert_allclose(tr.y, tr_r.y, rtol=1e-9, atol=1e-12)
    assert len(tr.events) == len(tr_r.events) == 1
    # Drawing.
    from bondgraph.draw import save_drawing
    out = tmp_path / "g.svg"
    save_drawing(m, out)
    assert out.stat().st_size > 1000


def test_unknown_type_lists_the_registered_ones(conductance):
    with pytest.raises(bondgraph.ModelError, match="G"):
        bondgraph.loads("format: hybond/1\nname: m\nelements:\n  x: {type: Q}\nbonds: []\n")
