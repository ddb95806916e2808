"""The input-derivative state shift x~ = x - S u (issue 12): a proper system whose
state equation needs du/dt, checked against a hand derivation and its transfer function."""
from __future__ import annotations

import numpy as np
import pytest
import sympy
from scipy.integrate import solve_ivp

import bondgraph
from bondgraph import DerivationError

# An effort source drives, through a 1-junction, a capacitor C1 (with R1 across
# it) in series with a gyrator loaded by an inertia Id. Behind the gyrator the
# inertia acts as a capacitor Ceq = Id/r^2; with the source fixing the voltage
# across the two "capacitors" in series, one storage element is in derivative
# causality and the other's state equation reads dU/dt:
#   Laplace, V1 = e_C1:  V1/U = Ceq s / ((C1 + Ceq) s + 1/R1)
#   with x = q_C1:  (1 + Ceq/C1) x' = Ceq U' - x/(R1 C1),
#   x~ = x - S U, S = C1 Ceq/(C1 + Ceq):  x~' = -(x~ + S U)/(R1 (C1 + Ceq)).
MODEL = """
format: hybond/1
name: gy_shift
parameters: {C1: 2.0, R1: 0.5, r: 3.0, Id: 4.5}
elements:
  U:  {type: Se, value: 1}
  s:  {type: "1"}
  c:  {type: "0"}
  C1: {type: C, value: C1}
  R1: {type: R, value: R1}
  gy: {type: GY, value: r}
  k:  {type: "0"}
  Id: {type: I, value: Id}
  v:  {type: De}
bonds: [U -> s, s -> c, c -> C1, c -> R1, c -> v, s -> gy, gy -> k, k -> Id]
"""
C1, R1, r, Id = 2.0, 0.5, 3.0, 4.5
Ceq = Id / r ** 2


def _tf(ss, s):
    A, B, C, D = (np.asarray(M, dtype=float) for M in ss.to_numpy())
    return (C @ np.linalg.solve(s * np.eye(A.shape[0]) - A, B) + D)[0, 0]


@pytest.mark.parametrize("states", ["energy", "coenergy"])
def test_shifted_state_space_matches_the_hand_derivation(states):
    model = bondgraph.loads(MODEL)
    ss = bondgraph.derive_state_space(model, states=states)
    assert ss.derivative_elements == ["Id"]          # the inertia, as in the issue
    assert ss.states == (["q_C1~"] if states == "energy" else ["e_C1~"])
    sym = {n: sympy.Symbol(n, real=True) for n in ("C1", "R1", "r", "Id")}
    ceq = sym["Id"] / sym["r"] ** 2
    S = sym["C1"] * ceq / (sym["C1"] + ceq)
    if states == "coenergy":
        S = S / sym["C1"]
    assert sympy.simplify(ss.shift[0, 0] - S) == 0
    a = -1 / (sym["R1"] * (sym["C1"] + ceq))
    assert sympy.simplify(ss.A[0, 0] - a) == 0
    assert sympy.simplify(ss.B[0, 0] - a * S) == 0
    for s in (0.3j, 1.0 + 2.0j, 5.0, 40.0):
        want = Ceq * s / ((C1 + Ceq) * s + 1 / R1)
        assert _tf(ss, s) == pytest.approx(want, rel=1e-12)


def test_simulation_of_the_shifted_model_matches_solve_ivp():
    # U = sin t, integrated between samples; the reference integrates the
    # hand ODE of V1 = e_C1 with U' given analytically
    model = bondgraph.loads(MODEL)
    tr = bondgraph.simulate(model, 6.0, 1e-2, inputs={"U": np.sin})
    ref = solve_ivp(lambda t, v: (Ceq * np.cos(t) - v / R1) / (C1 + Ceq), (0, 6.0), [0.0],
                    t_eval=tr.t, method="DOP853", rtol=1e-12, atol=1e-13)
    assert np.abs(tr.column("v") - ref.y[0]).max() < 1e-6


def test_descriptor_form_keeps_refusing_the_input_derivative():
    with pytest.raises(DerivationError, match="time derivative of input 'U'"):
        bondgraph.derive_state_space(bondgraph.loads(MODEL), descriptor=True)
