"""Loading valid files: the data model the rest of hybond relies on."""
from __future__ import annotations

import math

import networkx as nx
import pytest
import sympy

import bondgraph
from bondgraph import DEFAULT_MODE, ModelError
from bondgraph.model import symbol

RLC = """\
format: hybond/1            # required
name: rlc
description: series RLC driven by a voltage source
parameters:
  R1: 10
  L1: {value: 0.1, unit: H}
  C1: 1e-3
  tau: L1/R1
elements:
  U:  {type: Se, value: 12}
  j1: {type: "1"}
  R1: {type: R, value: R1}
  L1: {type: I, value: L1}
  C1: {type: C, value: C1}
  i:  {type: Df}
bonds:
  - U -> j1
  - j1 -> R1
  - j1 -> L1
  - j1 -> C1
  - j1 -> i
"""


def _model(body: str, head: str = "format: hybond/1\nname: m\n") -> bondgraph.BondGraph:
    return bondgraph.loads(head + body, file="m.yaml")


def test_issue_rlc_example():
    m = bondgraph.loads(RLC, file="rlc.yaml")
    assert m.name == "rlc" and m.description.startswith("series RLC")
    assert list(m.parameters) == ["R1", "L1", "C1", "tau"]
    p = m.parameters
    assert p["L1"].value == 0.1 and p["L1"].unit == "H" and p["C1"].value == 1e-3
    assert p["tau"].expr == symbol("L1") / symbol("R1") and p["tau"].derived
    assert p["tau"].value == pytest.approx(0.01)
    assert m.elements["R1"].value == symbol("R1")
    assert m.elements["U"].value == 12 and m.elements["j1"].type == "1"
    assert [b.name for b in m.bonds] == ["b1", "b2", "b3", "b4", "b5"]
    assert isinstance(m.graph, nx.DiGraph) and m.graph.has_edge("j1", "L1")
    assert m.graph.edges["j1", "L1"]["bond"].name == "b3"
    assert list(m.modes) == [DEFAULT_MODE] and m.automaton is None
    assert m.inputs == ["U"] and m.outputs == ["i"]
    assert [e.name for e in m.storage_elements] == ["L1", "C1"]
    assert m.source == "rlc.yaml"


def test_locations_of_everything():
    m = bondgraph.loads(RLC, file="rlc.yaml")
    loc = m.elements["L1"].location
    assert (loc.file, loc.line, loc.column) == ("rlc.yaml", 13, 3)
    assert (m.parameters["tau"].location.line, m.parameters["tau"].location.column) == (8, 3)
    assert (m.bonds[2].location.line, m.bonds[2].location.column) == (19, 5)


def test_paper_model(paper_model_path):
    m = bondgraph.load(paper_model_path)
    p = m.parameters
    # Derived parameters of the paper, Eq. (8)-(9).
    assert p["r"].value == pytest.approx(1.59e-6 * 1e3 * 9.8)
    assert p["Rh"].value == pytest.approx(9.8e3 / (1e3 * 9.8))
    assert p["r"].expr == symbol("Cy") * symbol("rho") * symbol("g")
    assert m.switches == ["valve"]
    assert list(m.modes) == ["closed", "open"]
    assert m.modes["closed"].off == ("valve",) and m.modes["open"].off == ()
    a = m.automaton
    assert a.initial == "closed"
    assert [(t.source, t.target) for t in a.transitions] == [("closed", "open"), ("open", "closed")]
    assert a.transitions[0].guard.expr == sympy.Ge(symbol("l"), 1.5)
    assert a.transitions[1].guard.evaluate({"l": 0.5}) is True
    assert a.transitions[1].guard.outputs == ("l",)
    assert m.outputs == ["i", "omega", "l"] and m.inputs == ["U"]
    assert m.off_junctions() == frozenset({"valve"})


def test_literal_values_become_implicit_parameters():
    m = _model("""
parameters:
  R: 5
elements:
  j: {type: "1"}
  R: {type: R, value: 2.5}
  C: {type: C, value: 1e-3}
  U: {type: Se, value: 3}
  T: {type: TF, value: "1/2"}
  j2: {type: "0"}
  Q: {type: R, value: 2*R}
bonds: [j -> R, j -> C, U -> j, j -> T, T -> j2, j2 -> Q]
""")
    p = m.parameters
    assert list(p) == ["R", "R_value", "C", "T"]
    assert p["R_value"].implicit and p["R_value"].value == 2.5
    assert m.elements["R"].value == symbol("R_value")
    assert m.elements["C"].value == symbol("C") and p["C"].value == 1e-3
    assert p["T"].value == 0.5 and p["T"].expr == sympy.Rational(1, 2)
    assert not p["R"].implicit
    assert m.elements["U"].value == 3 and "U" not in p      # source: nominal value only
    assert m.elements["Q"].value == 2 * symbol("R")         # expression: no implicit parameter


def test_unquoted_junction_types_and_bond_forms():
    m = _model("""
elements:
  U: {type: Sf}
  a: {type: 0}
  b: {type: 1}
  R: {type: R, value: 1}
  C: {type: C, value: 1}
  e: {type: De}
bonds:
  - U -> a
  - [a, b]
  - {from: b, to: R, name: b_r}
  - a->C
  - {from: a, to: e}
""")
    assert m.elements["a"].type == "0" and m.elements["b"].type == "1"
    assert [(b.name, b.tail, b.head) for b in m.bonds] == [
        ("b1", "U", "a"), ("b2", "a", "b"), ("b_r", "b", "R"), ("b4", "a", "C"), ("b5", "a", "e")]
    assert m.bond("b_r").index == 2


def test_yaml11_booleans_do_not_leak_into_modes():
    m = _model("""
elements:
  U: {type: Se}
  j: {type: "0"}
  on: {type: "1", switch: true}
  R: {type: R, value: 1}
bonds: [U -> j, j -> on, on -> R]
modes:
  off: {off: [on]}
  yes: {}
automaton:
  initial: off
  transitions: []
""")
    assert list(m.modes) == ["off", "yes"] and m.modes["off"].off == ("on",)
    assert m.automaton.initial == "off"


def test_switch_must_be_a_real_boolean():
    with pytest.raises(ModelError, match="switch must be true or false"):
        _model("""
elements:
  j: {type: "1", switch: yes}
  R: {type: R, value: 1}
bonds: [j -> R]
""")


def test_modulated_sources_signals_and_detectors():
    m = _model("""
parameters:
  K1: 2
signals: [y1]
elements:
  j: {type: "1"}
  L: {type: I, value: 1}
  i: {type: Df}
  inj: {type: MSe, value: K1*(y1 - i)}
  u: {type: MSe}
bonds: [inj -> j, u -> j, j -> L, j -> i]
""")
    assert m.is_modulated("inj") and not m.is_modulated("u")
    assert m.inputs == ["u", "y1"]
    assert m.elements["inj"].value == symbol("K1") * (symbol("y1") - symbol("i"))
    assert list(m.signals) == ["y1"]


def test_signals_as_mapping_with_units():
    m = _model("""
signals:
  w: {unit: rad/s, description: reference}
  v:
elements:
  j: {type: "1"}
  L: {type: I, value: 1}
  M: {type: MSf, value: w + v}
bonds: [M -> j, j -> L]
""")
    assert m.signals["w"].unit == "rad/s" and m.signals["v"].unit is None


@pytest.mark.parametrize("clash, body", [
    ("output", "parameters: {i: 1}\nelements:\n  j: {type: '1'}\n  L: {type: I, value: 1}\n"
               "  i: {type: Df}\nbonds: [j -> L, j -> i]\n"),
    ("signal", "parameters: {w: 1}\nsignals: [w]\nelements:\n  j: {type: '1'}\n"
               "  L: {type: I, value: 1}\nbonds: [j -> L]\n"),
    ("input", "signals: [u]\nelements:\n  j: {type: '1'}\n  u: {type: MSe}\n"
              "  L: {type: I, value: 1}\nbonds: [u -> j, j -> L]\n"),
])
def test_output_and_signal_names_must_not_clash_with_parameters(clash, body):
    with pytest.raises(ModelError) as ei:
        _model(body)
    assert [p.code for p in ei.value.problems] == ["M205"]
    assert "rename" in ei.value.problems[0].hint


def test_se_reading_an_output_is_told_to_use_mse():
    with pytest.raises(ModelError) as ei:
        _model("""
elements:
  j: {type: "1"}
  L: {type: I, value: 1}
  i: {type: Df}
  S: {type: Se, value: 2*i}
bonds: [S -> j, j -> L, j -> i]
""")
    (p,) = ei.value.problems
    assert p.code == "M206" and "MSe" in p.hint


def test_parameters_in_file_order_may_reference_later_ones():
    m = _model("""
parameters:
  a: b*c
  b: 2
  c: {value: b + 1, description: three}
  d: sqrt(b)*pi
elements:
  j: {type: "0"}
  C: {type: C, value: a}
bonds: [j -> C]
""")
    assert list(m.parameters) == ["a", "b", "c", "d"]
    assert m.parameters["a"].value == 6 and m.parameters["c"].description == "three"
    assert m.parameters["d"].value == pytest.approx(math.sqrt(2) * math.pi)
    vals = m.parameter_values({"b": 3})
    assert vals[symbol("a")] == pytest.approx(12)


def test_self_cycle_is_named():
    with pytest.raises(ModelError, match=r"circular parameter definition: a -> a"):
        _model("parameters: {a: a + 1}\nelements: {j: {type: '0'}, C: {type: C, value: a}}\n"
               "bonds: [j -> C]\n")


def test_junction_with_one_bond_and_one_port_to_one_port_are_fine():
    m = _model("""
elements:
  U: {type: Se, value: 1}
  R: {type: R, value: 2}
  j: {type: "1"}
  C: {type: C, value: 1}
bonds: [U -> R, j -> C]
""")
    assert len(m.bonds) == 2


def test_switched_junctions_without_modes_is_one_mode_all_on():
    m = _model("""
elements:
  U: {type: Se}
  v: {type: "1", switch: true}
  R: {type: R, value: 1}
bonds: [U -> v, v -> R]
""")
    assert list(m.modes) == [DEFAULT_MODE] and m.off_junctions() == frozenset()


def test_detector_without_bond_is_reported():
    with pytest.raises(ModelError) as ei:
        _model("""
elements:
  U: {type: Se}
  j: {type: "0"}
  l: {type: De}
  q: {type: De}
bonds: [U -> j, j -> l]
""")
    assert [p.code for p in ei.value.problems] == ["M310"]


def test_guards_with_and_or_not_and_chains():
    m = _model("""
elements:
  U: {type: Se}
  j: {type: "0"}
  v: {type: "1", switch: true}
  R: {type: R, value: 1}
  l: {type: De}
bonds: [U -> j, j -> v, v -> R, j -> l]
modes: {a: {off: [v]}, b: {}}
automaton:
  initial: a
  transitions:
    - {from: a, to: b, when: "0.8 < l < 1.5 or not l > -1"}
""")
    g = m.automaton.transitions[0].guard
    assert g.evaluate({"l": 1.0}) and g.evaluate({"l": -2.0}) and not g.evaluate({"l": 2.0})


def test_all_problems_are_reported_sorted():
    with pytest.raises(ModelError) as ei:
        _model("""
parameters: {a: zz}
elements:
  j: {type: "1"}
  R: {type: Rx, value: 1}
  L: {type: I}
bonds: [j -> R, j -> nope]
""")
    codes = [p.code for p in ei.value.problems]
    assert codes == ["M051", "M201", "M202", "M310", "M302"]
    assert "5 problems" in str(ei.value)


def test_bytes_input_and_no_file():
    m = bondgraph.loads(RLC.encode())
    assert m.source is None and m.elements["L1"].location.file is None


def test_unreadable_elements_section_does_not_cascade():
    with pytest.raises(ModelError) as ei:
        _model("""
elements:
  - U: {type: Se}
  - j: {type: "1"}
bonds:
  - U -> j
  - 3
modes:
  a: {off: [j]}
automaton:
  initial: a
  transitions:
    - {from: a, to: a, when: "y > 1"}
""")
    assert [(p.code, p.line) for p in ei.value.problems] == [("M014", 5), ("M301", 9)]


def test_the_documented_example_loads():
    import re
    from pathlib import Path
    doc = (Path(__file__).resolve().parent.parent / "docs" / "model-format.md").read_text()
    first = re.search(r"```yaml\n(.*?)```", doc, re.S).group(1)
    m = bondgraph.loads(first)
    assert m.name == "rlc" and m.parameters["tau"].value == pytest.approx(0.01)
