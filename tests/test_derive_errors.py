"""What cannot be derived is refused with a clear, located message."""
from __future__ import annotations

from pathlib import Path

import pytest
import sympy

import bondgraph
from bondgraph import (BondGraph, CausalityError, CausalityResult, DerivationError, Element,
                       Parameter)
from bondgraph.model import make_bonds, symbol

FIXTURES = Path(__file__).parent / "fixtures" / "derive"

RL_TEMPLATE = """\
format: hybond/1
name: modulated
parameters:
  R: {{value: 1}}
  L: {{value: 0.5}}
  K: {{value: 10}}
signals: [r]
elements:
  V:  {{type: MSe, value: "{law}"}}
  s:  {{type: "1"}}
  R:  {{type: R, value: R}}
  L:  {{type: I, value: L}}
  i:  {{type: Df}}
bonds:
  - V -> s
  - s -> R
  - s -> L
  - s -> i
"""


def test_singular_signal_loop():
    model = bondgraph.load(FIXTURES / "singular_signal_loop.yaml")
    with pytest.raises(DerivationError, match=r"signal loop through .* is singular"):
        bondgraph.derive_state_space(model)


def test_singular_algebraic_loop():
    text = """\
format: hybond/1
name: negative_resistor
parameters:
  Ra: {value: 2}
elements:
  U:  {type: Se, value: 1}
  s:  {type: "1"}
  R1: {type: R, value: Ra}
  n:  {type: "0"}
  R2: {type: R, value: -Ra}
bonds:
  - U -> s
  - s -> R1
  - s -> n
  - n -> R2
"""
    model = bondgraph.loads(text)
    assert bondgraph.assign_causality(model).algebraic_loops
    with pytest.raises(DerivationError, match=r"algebraic loop through .*R1.*R2.* is singular"):
        bondgraph.derive_state_space(model)


def test_output_needing_an_input_derivative_is_located():
    path = FIXTURES / "source_on_capacitor.yaml"
    with pytest.raises(DerivationError) as info:
        bondgraph.derive_state_space(bondgraph.load(path))
    msg = str(info.value)
    assert msg.startswith(f"{path}:20:3: output 'iU'")
    assert "time derivative of input 'U' (differentiated by C)" in msg and "hint:" in msg


def test_state_equation_needing_an_input_derivative():
    # A second circuit driven by a source modulated by the source current iU
    # (= C dU/dt + iL): the state equation of L2 needs dU/dt, which the state
    # shift p_L2~ = p_L2 - K C U removes (tests/test_state_shift.py); the
    # output iU itself still needs dU/dt and stays an error.
    text = (FIXTURES / "source_on_capacitor.yaml").read_text()
    text = text.replace("parameters:\n", "parameters:\n  K: {value: 2}\n  L2: {value: 1}\n")
    text = text.replace("elements:\n", "elements:\n  V2: {type: MSe, value: K*iU}\n"
                                       "  s2: {type: '1'}\n  L2: {type: I, value: L2}\n")
    text += "  - V2 -> s2\n  - s2 -> L2\n"
    with pytest.raises(DerivationError, match=r"output 'iU' depends on the time "
                                              r"derivative of input 'U'"):
        bondgraph.derive_state_space(bondgraph.loads(text))


def test_nonlinear_modulation_is_refused():
    with pytest.raises(DerivationError, match=r"MSe 'V' is not linear in 'i'"):
        bondgraph.derive_state_space(bondgraph.loads(RL_TEMPLATE.format(law="K*i*i")))


def test_constant_part_of_a_modulation_is_refused():
    with pytest.raises(DerivationError, match=r"constant part 2\*K .*declare the constant as a "
                                              r"signal"):
        bondgraph.derive_state_space(bondgraph.loads(RL_TEMPLATE.format(law="K*(2 - i)")))


def test_linear_modulation_over_signal_and_output():
    ss = bondgraph.derive_state_space(bondgraph.loads(RL_TEMPLATE.format(law="K*r - 3*K*i")))
    R, L, K = (symbol(n) for n in "RLK")
    assert sympy.simplify(ss.A[0, 0] + (R + 3 * K) / L) == 0 and ss.B[0, 0] == K


def test_causal_conflict_is_a_causality_error():
    text = """\
format: hybond/1
name: two_sources
elements:
  U1: {type: Se, value: 1}
  U2: {type: Se, value: 2}
  n:  {type: "0"}
  C:  {type: C, value: 1}
bonds:
  - U1 -> n
  - U2 -> n
  - n -> C
"""
    with pytest.raises(CausalityError, match=r"(?s)cannot derive mode 'default'.*C101"):
        bondgraph.derive_state_space(bondgraph.loads(text))


def _series_lc():
    L, C = symbol("L"), symbol("C")
    params = {"L": Parameter("L", L, sympy.Integer(1), 1.0),
              "C": Parameter("C", C, sympy.Integer(1), 1.0)}
    els = [Element("U", "Se", sympy.Integer(1)), Element("j", "1"), Element("L", "I", L),
           Element("C", "C", C)]
    return BondGraph("lc", elements=els, bonds=make_bonds([("U", "j"), ("j", "L"), ("j", "C")]),
                     parameters=params)


def test_loop_through_derivative_elements_is_refused():
    # A consistent but perverse causality: L and C both in derivative causality
    # (C imposes the loop current). The equations then close a loop through
    # time derivatives, which is not an explicit ODE.
    model = _series_lc()
    causality = CausalityResult("default", strokes={"b1": "j", "b2": "j", "b3": "C"},
                                derivative=["L", "C"])
    with pytest.raises(DerivationError, match=r"causal loop runs through .*derivative causality"):
        bondgraph.derive_state_space(model, causality=causality)


def test_inconsistent_strokes_are_refused():
    model = _series_lc()
    # Two bonds impose the flow of the 1-junction (L in integral causality, C too).
    causality = CausalityResult("default", strokes={"b1": "j", "b2": "L", "b3": "j"},
                                states=["L", "C"])
    bad = CausalityResult("default", strokes={"b1": "j", "b2": "L", "b3": "C"},
                          states=["L"], derivative=["C"])
    with pytest.raises(DerivationError, match=r"1-junction 'j' must have exactly one bond "
                                              r"imposing its common flow; bonds imposing it: b2, b3"):
        bondgraph.derive_state_space(model, causality=bad)
    ok = bondgraph.derive_state_space(model, causality=causality)
    assert ok.states == ["p_L", "q_C"]
    missing = CausalityResult("default", strokes={"b1": "j", "b2": "L"}, states=["L", "C"])
    with pytest.raises(DerivationError, match=r"bond 'b3' \(j -> C\) has no causal stroke"):
        bondgraph.derive_state_space(model, causality=missing)


def test_causality_of_another_mode_and_bad_state_kind():
    model = _series_lc()
    other = CausalityResult("other", strokes={"b1": "j", "b2": "L", "b3": "j"}, states=["L", "C"])
    with pytest.raises(DerivationError, match="causality given is for mode 'other'"):
        bondgraph.derive_state_space(model, causality=other)
    with pytest.raises(DerivationError, match="states must be 'energy' or 'coenergy'"):
        bondgraph.derive_state_space(model, states="momentum")


def test_zero_value_divisor_is_refused():
    model = _series_lc()
    els = dict(model.elements)
    els["C"] = Element("C", "C", sympy.Integer(0))
    zero = BondGraph("lc0", elements=list(els.values()), bonds=model.bonds,
                     parameters=model.parameters)
    with pytest.raises(DerivationError, match=r"C element 'C' has value 0"):
        bondgraph.derive_state_space(zero, states="energy")
