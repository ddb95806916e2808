"""The equation layer: sparse linear combinations, loop solving, causal definitions."""
from __future__ import annotations

import pytest
import sympy

import bondgraph
from bondgraph.equations import SingularSystem, causal_equations, evaluate, lc_add, solve_linear
from bondgraph.model import symbol

a, b, c = symbol("a"), symbol("b"), symbol("c")
T, S = ("u", 0), ("u", 1)


def test_lc_add_drops_cancelled_terms():
    acc = {T: a, S: b}
    lc_add(acc, {T: a, S: c}, sympy.S.NegativeOne)
    assert acc == {S: b - c}


def test_solve_linear_chain():
    # x = a*y + t,  y = b*x + s  ->  x = (t + a s)/(1 - a b)
    x, y = ("e", "x"), ("e", "y")
    sol = solve_linear({x: {y: a, T: 1}, y: {x: b, S: 1}}, [x, y])
    assert sympy.simplify(sol[x][T] - 1 / (1 - a * b)) == 0
    assert sympy.simplify(sol[x][S] - a / (1 - a * b)) == 0
    assert sympy.simplify(sol[y][T] - b / (1 - a * b)) == 0


def test_solve_linear_needs_row_pivoting():
    # Both diagonal pivots vanish (x = x + y - t, y = y + x - s) but the
    # system is regular: x = s, y = t.
    x, y = ("e", "x"), ("e", "y")
    sol = solve_linear({x: {x: 1, y: 1, T: -1}, y: {y: 1, x: 1, S: -1}}, [x, y])
    assert sol == {x: {S: 1}, y: {T: 1}}


def test_solve_linear_detects_exact_singularity():
    # x = (a/b) * (b/a) x + t looks regular term by term, but 1 - 1 = 0.
    x = ("e", "x")
    with pytest.raises(SingularSystem):
        solve_linear({x: {x: (a / b) * (b / a), T: 1}}, [x])
    y = ("e", "y")
    with pytest.raises(SingularSystem):
        solve_linear({x: {y: c, T: 1}, y: {x: 1 / c, S: 1}}, [x, y])


def test_causal_definitions_of_a_series_rlc(models_dir):
    model = bondgraph.load(models_dir / "series_rlc.yaml")
    eqs = causal_equations(model, bondgraph.assign_causality(model), "energy")
    assert eqs.states == ["L1", "C1"] and eqs.inputs == ["U"] and eqs.outputs == ["i"]
    values = evaluate(eqs, [("xdot", 0), ("xdot", 1), ("y", "i")])
    R1, L1, C1 = symbol("R1"), symbol("L1"), symbol("C1")
    p, q, U = ("x", 0), ("x", 1), ("u", 0)
    assert values[("xdot", 0)] == {U: 1, p: -R1 / L1, q: -1 / C1}
    assert values[("xdot", 1)] == {p: 1 / L1}
    assert values[("y", "i")] == {p: 1 / L1}


def test_reversed_one_port_bonds_keep_the_physics():
    # R1 -> j and C1 -> j instead of j -> R1, j -> C1: the element laws use the
    # inward flow, so the state equations are those of the file orientation
    # up to the sign of q (q counts the charge flowing *into* C1 either way).
    text = """\
format: hybond/1
name: reversed
parameters: {R1: {value: 10}, L1: {value: 0.1}, C1: {value: 0.001}}
elements:
  U: {type: Se, value: 1}
  j: {type: "1"}
  R1: {type: R, value: R1}
  L1: {type: I, value: L1}
  C1: {type: C, value: C1}
bonds: [U -> j, R1 -> j, L1 -> j, C1 -> j]
"""
    ss = bondgraph.derive_state_space(bondgraph.loads(text))
    R1, L1, C1 = symbol("R1"), symbol("L1"), symbol("C1")
    # L1 -> j: inward flow of L1 is -f, so p counts the other way round; the
    # circuit is the same: the characteristic polynomial is unchanged.
    s = sympy.Symbol("s")
    charpoly = sympy.expand((s * sympy.eye(2) - ss.A).det() * L1 * C1)
    assert sympy.expand(charpoly - (L1 * C1 * s**2 + R1 * C1 * s + 1)) == 0
