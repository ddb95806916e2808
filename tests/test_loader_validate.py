"""bondgraph.validate on models built in Python (no file, no loader)."""
from __future__ import annotations

import sympy

import bondgraph
from bondgraph import (Automaton, Bond, BondGraph, Element, Guard, Mode, Parameter, Signal,
                       Transition)
from bondgraph.model import make_bonds, symbol


def _rlc(**changes) -> BondGraph:
    R, L, C = symbol("R"), symbol("L"), symbol("C")
    params = [Parameter("R", R, sympy.Integer(1), 1.0), Parameter("L", L, sympy.Integer(1), 1.0),
              Parameter("C", C, sympy.Integer(1), 1.0)]
    els = [Element("U", "Se", sympy.Integer(1)), Element("j", "1"), Element("R", "R", R),
           Element("L", "I", L), Element("C", "C", C), Element("i", "Df")]
    bonds = make_bonds([("U", "j"), ("j", "R"), ("j", "L"), ("j", "C"), ("j", "i")])
    parts = dict(name="rlc", elements=els, bonds=bonds, parameters=params)
    parts.update(changes)
    return BondGraph(**parts)


def _codes(model):
    return [p.code for p in bondgraph.validate(model)]


def test_valid_programmatic_model():
    assert bondgraph.validate(_rlc()) == []


def test_loaded_models_agree(paper_model_path):
    assert bondgraph.validate(bondgraph.load(paper_model_path)) == []


def test_structural_problems_of_programmatic_models():
    m = _rlc()
    els = list(m.elements.values()) + [Element("T", "TF", symbol("R")), Element("k", "Df"),
                                       Element("X", "Q"), Element("R2", "R", None, switch=True)]
    bonds = m.bonds + [Bond("b6", "j", "T", 5), Bond("b7", "T", "k", 6), Bond("b2", "j", "j", 7),
                       Bond("b9", "R", "j", 8), Bond("b10", "j", "R2", 9)]
    codes = _codes(BondGraph("1x", elements=els, bonds=bonds, parameters=m.parameters))
    assert sorted(codes) == sorted(["M020", "M201", "M202", "M204", "M305", "M303", "M304",
                                    "M312"])


def test_parameter_cycles_and_undefined_references():
    a, b = symbol("a"), symbol("b")
    params = [Parameter("a", a, b + 1, 0.0), Parameter("b", b, 2 * a, 0.0),
              Parameter("c", symbol("c"), symbol("zz"), 0.0)]
    codes = _codes(_rlc(parameters=params + list(_rlc().parameters.values())))
    assert sorted(codes) == ["M103", "M104"]


def test_modes_automaton_and_guards():
    modes = [Mode("a", ("j", "nope", "j")), Mode("b")]
    guard = Guard("zz > 1", sympy.Gt(symbol("zz"), 1))
    auto = Automaton("c", (Transition("a", "d", guard),))
    codes = _codes(_rlc(modes=modes, automaton=auto))
    assert sorted(codes) == sorted(["M403", "M402", "M401", "M501", "M503", "M504"])


def test_namespace_clashes_and_value_names():
    m = _rlc()
    els = list(m.elements.values())
    els[0] = Element("U", "Se", symbol("i"))            # Se reading an output
    sig = [Signal("R")]                                  # signal named like a parameter
    codes = _codes(_rlc(elements=els, signals=sig))
    assert sorted(codes) == ["M205", "M206"]


def test_reserved_and_keyword_names():
    m = _rlc()
    els = list(m.elements.values()) + [Element("sqrt", "0"), Element("class", "1")]
    bonds = m.bonds + [Bond("b6", "sqrt", "class", 5)]
    codes = _codes(_rlc(elements=els, bonds=bonds))
    assert codes == ["M020", "M020"]


def test_plain_python_numbers_are_reported_not_crashed_on():
    m = _rlc()
    els = list(m.elements.values())
    els[2] = Element("R", "R", 2.0)
    params = list(m.parameters.values()) + [Parameter("z", symbol("z"), 3.0, 3.0)]
    codes = _codes(_rlc(elements=els, parameters=params))
    assert codes == ["M014", "M014"]
