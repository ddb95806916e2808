"""StateSpaceModel: numeric evaluation, python-control export, printing, transfer functions."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import sympy

import bondgraph
from bondgraph import Parameter, StateSpaceModel
from bondgraph.model import symbol

FIXTURES = Path(__file__).parent / "fixtures" / "derive"


@pytest.fixture(scope="module")
def paper_open(paper_model_path):
    return bondgraph.derive_state_space(bondgraph.load(paper_model_path), "open",
                                        states="coenergy")


def test_to_numpy_uses_file_values_and_overrides(paper_open):
    A, B, C, D = paper_open.to_numpy()
    assert A.dtype == float and A.shape == (3, 3) and B.shape == (3, 1) and D.shape == (3, 1)
    assert A[0, 0] == pytest.approx(-4 / 55e-3)
    A2 = paper_open.to_numpy({"Ra": 8})[0]
    assert A2[0, 0] == pytest.approx(-8 / 55e-3) and A2[1, 1] == A[1, 1]
    with pytest.raises(bondgraph.ModelError, match="unknown parameter"):
        paper_open.to_numpy({"nope": 1})


def test_missing_value_is_a_clear_error():
    x = symbol("x")
    ss = StateSpaceModel(A=sympy.Matrix([[-x]]), B=sympy.Matrix([[1]]), C=sympy.Matrix([[1]]),
                         D=sympy.Matrix([[0]]), states=["q_C"], inputs=["u"], outputs=["y"],
                         mode="default")
    with pytest.raises(ValueError, match=r"entry \(0, 0\) = -x has no value for x"):
        ss.to_numpy()


def test_bare_symbol_entries_evaluate(models_dir):
    # quarter car: A[1, 0] is the bare symbol kt (a stiffness = 1/compliance)
    ss = bondgraph.derive_state_space(bondgraph.load(models_dir / "quarter_car.yaml"))
    assert ss.A[1, 0] == symbol("kt")
    assert ss.to_numpy()[0][1, 0] == pytest.approx(160000.0)


def test_to_control_names_and_response(paper_open):
    sys = paper_open.to_control()
    assert sys.state_labels == ["f_La", "f_J", "e_tank"]
    assert sys.input_labels == ["U"] and sys.output_labels == ["i", "omega", "l"]
    A, B, C, D = paper_open.to_numpy()
    dc = -C @ np.linalg.solve(A, B) + D
    np.testing.assert_allclose(np.asarray(sys.dcgain()).reshape(3), dc[:, 0], rtol=1e-9)


def test_str_and_latex(paper_open):
    text = str(paper_open)
    assert text.splitlines()[0] == "state space of dc_motor_pump_tank, mode open (coenergy states)"
    assert "  x = [f_La, f_J, e_tank]" in text and "[k/J, -f/J, -r/J]" in text
    tex = paper_open.latex()
    assert r"\frac{k}{J}" in tex and tex.count(r"\begin{matrix}") == 7
    assert paper_open.u0.tolist() == [48.0]


def test_transfer_function_of_a_state_free_model():
    ss = bondgraph.derive_state_space(bondgraph.load(FIXTURES / "signal_loop.yaml"))
    R, K = symbol("R"), symbol("K")
    assert sympy.simplify(ss.transfer_function()[0, 0] - K / (R + K)) == 0


def test_transfer_function_honours_the_descriptor_matrix():
    model = bondgraph.load(FIXTURES / "parallel_capacitors.yaml")
    d = bondgraph.derive_state_space(model, descriptor=True)
    e = bondgraph.derive_state_space(model)
    assert d.E is not None and d.E != sympy.eye(1)
    assert sympy.simplify(d.transfer_function() - e.transfer_function()) == sympy.zeros(2, 1)


def test_transfer_function_is_cancelled():
    R, L = symbol("R"), symbol("L")
    params = {"R": Parameter("R", R, sympy.Integer(2), 2.0), "L": Parameter("L", L, sympy.Integer(4), 4.0)}
    ss = StateSpaceModel(A=sympy.Matrix([[-R / L]]), B=sympy.Matrix([[1]]), C=sympy.Matrix([[1 / L]]),
                         D=sympy.zeros(1, 1), states=["p_L"], inputs=["U"], outputs=["i"],
                         mode="default", parameters=params)
    s = sympy.Symbol("s")
    G = ss.transfer_function(s)[0, 0]
    num, den = sympy.fraction(G)
    assert sympy.expand(num) == 1 and sympy.expand(den - (L * s + R)) == 0


def test_non_finite_entry_names_the_zero_parameter():
    ss = bondgraph.derive_state_space(bondgraph.load(FIXTURES / "zero_capacitance.yaml"))
    assert ss.A[0, 0] == -1 / (symbol("C") * symbol("R"))     # symbolic form is fine
    with pytest.raises(ValueError, match=r"not a finite number .*\(C = 0\)"):
        ss.to_numpy()
    assert ss.to_numpy({"C": 2})[0][0, 0] == pytest.approx(-0.5)


def test_descriptor_model_numeric_forms():
    model = bondgraph.load(FIXTURES / "parallel_capacitors.yaml")
    d = bondgraph.derive_state_space(model, descriptor=True)
    e = bondgraph.derive_state_space(model)
    # to_numpy is always the explicit ODE; descriptor_numpy keeps E.
    for got, want in zip(d.to_numpy(), e.to_numpy()):
        np.testing.assert_allclose(got, want)
    E, A, B, C, D = d.descriptor_numpy()
    np.testing.assert_allclose(E, [[4.0]])          # 1 + C2/C1 with C2 = 3 C1
    np.testing.assert_allclose(np.linalg.solve(E, A), e.to_numpy()[0])
    assert "descriptor form: E x' = A x + B u" in str(d) and d.latex(environment=None).startswith("x = ")
    assert "E = " in d.latex(environment=None)
    E0 = e.descriptor_numpy()[0]
    np.testing.assert_allclose(E0, np.eye(1))


def test_float_dag_evaluation_matches_sympy_on_shared_expressions():
    """to_numpy's memoised float walk equals sympy's own evaluation."""
    import math

    from hypothesis import given, settings
    from hypothesis import strategies as st

    from bondgraph.statespace import _float_dag

    a, b, c = sympy.symbols("a b c", real=True)
    leaves = st.sampled_from([a, b, c, sympy.Integer(2), sympy.Rational(1, 3), sympy.pi])

    def extend(children):
        return st.one_of(
            st.tuples(children, children).map(lambda t: t[0] + t[1]),
            st.tuples(children, children).map(lambda t: t[0] * t[1]),
            st.tuples(children, children).map(lambda t: t[0] / (t[1] ** 2 + 1)),
            # bounded arguments keep the reference well conditioned: sin of a huge
            # float argument differs from sympy's high-precision value by itself
            children.map(lambda e: sympy.exp(e / (e ** 2 + 1))),
            children.map(lambda e: sympy.sqrt(e ** 2 + 1)),
            children.map(lambda e: sympy.sin(e / (e ** 2 + 1))))

    @settings(max_examples=300, deadline=None)
    @given(st.recursive(leaves, extend, max_leaves=12),
           st.floats(0.1, 3), st.floats(0.1, 3), st.floats(0.1, 3))
    def check(expr, va, vb, vc):
        subs = {a: va, b: vb, c: vc}
        try:
            ref = float(expr.subs(subs).evalf())
        except (OverflowError, TypeError):
            return
        if not math.isfinite(ref):
            return
        assert _float_dag(expr, subs, {}) == pytest.approx(ref, rel=1e-9, abs=1e-12)

    check()


def test_numeric_errors_name_the_missing_or_zero_parameter():
    from bondgraph.statespace import _numeric

    x, y = sympy.symbols("x y", real=True)
    with pytest.raises(ValueError, match="no value for y"):
        _numeric(sympy.Matrix([[x + y]]), {x: 1.0})
    with pytest.raises(ValueError, match=r"not a finite number .*\(y = 0\)"):
        _numeric(sympy.Matrix([[x / y]]), {x: 1.0, y: 0.0})
