"""The reference paper's model: Abboudi & Belmajdoub, JESA 54(5) 2021, Eq. (12)-(14), (19)-(21).

The paper uses co-energy states X = (i, omega, l) = (f_La, f_J, e_tank) and
derived parameters r = Cy rho g (pump modulus), Rh = R/(rho g), Ch = S.
"""
from __future__ import annotations

import numpy as np
import pytest
import sympy

import bondgraph
from bondgraph.model import symbol

Ra, La, J, f, k, Cy, rho, g, S, R = (symbol(n) for n in
                                     ("Ra", "La", "J", "f", "k", "Cy", "rho", "g", "S", "R"))
r, Rh, Ch = symbol("r"), symbol("Rh"), symbol("Ch")


@pytest.fixture(scope="module")
def paper(paper_model_path):
    return bondgraph.load(paper_model_path)


def _zero(M):
    return sympy.simplify(M) == sympy.zeros(*M.shape)


def expected_A(mode: str, expanded: bool) -> sympy.Matrix:
    """Eq. (12) (valve open, mode 2) and Eq. (19) (valve closed, mode 1), as printed."""
    rr = Cy * rho * g if expanded else r
    SS = S if expanded else Ch
    RRh = R / (rho * g) if expanded else Rh
    a33 = -1 / (RRh * SS) if mode == "open" else 0
    return sympy.Matrix([[-Ra / La, -k / La, 0],
                         [k / J, -f / J, -rr / J],
                         [0, rr / SS, a33]])


@pytest.mark.parametrize("mode", ["open", "closed"])
@pytest.mark.parametrize("expanded", [False, True])
def test_paper_equations_12_to_14_and_19_to_21(paper, mode, expanded):
    ss = bondgraph.derive_state_space(paper, mode, states="coenergy", expand_parameters=expanded)
    assert ss.states == ["f_La", "f_J", "e_tank"]
    assert ss.state_elements == ["La", "J", "tank"]
    assert ss.inputs == ["U"] and ss.outputs == ["i", "omega", "l"]
    assert ss.mode == mode and ss.state_kind == "coenergy" and ss.E is None
    assert _zero(ss.A - expected_A(mode, expanded))
    assert _zero(ss.B - sympy.Matrix([1 / La, 0, 0]))           # Eq. (13), (20)
    assert ss.C == sympy.eye(3)                                  # Eq. (14), (21)
    assert ss.D == sympy.zeros(3, 1)


def test_paper_expanded_entries_are_the_printed_forms(paper):
    # Structural equality, not just simplify(...) == 0: the entries read as in the paper.
    A = bondgraph.derive_state_space(paper, "open", states="coenergy", expand_parameters=True).A
    assert A[1, 2] == -Cy * rho * g / J
    assert A[2, 1] == Cy * rho * g / S
    assert A[2, 2] == -rho * g / (R * S)
    A = bondgraph.derive_state_space(paper, "open", states="coenergy").A
    assert A[1, 2] == -r / J and A[2, 2] == -1 / (Rh * Ch)


def test_paper_numeric_matrices_with_table_3(paper):
    ss = bondgraph.derive_state_space(paper, "open", states="coenergy")
    A, B, C, D = ss.to_numpy()
    r_num = 1.59e-6 * 1e3 * 9.8
    np.testing.assert_allclose(A, [[-4 / 55e-3, -0.002 / 55e-3, 0],
                                   [0.002 / 43e-6, -26e-5 / 43e-6, -r_num / 43e-6],
                                   [0, r_num / 1, -1 / (9.8e3 / (1e3 * 9.8) * 1)]], rtol=1e-12)
    np.testing.assert_allclose(B, [[1 / 55e-3], [0], [0]])
    np.testing.assert_allclose(ss.u0, [48.0])
    # Overriding a base parameter moves the derived ones (Rh = R/(rho g)).
    A2 = ss.to_numpy({"R": 2 * 9.8e3})[0]
    assert A2[2, 2] == pytest.approx(-0.5)


def test_default_mode_is_the_automaton_initial_one(paper):
    assert bondgraph.derive_state_space(paper).mode == "closed"
    modes = bondgraph.derive_all_modes(paper, states="coenergy")
    assert list(modes) == ["closed", "open"]
    assert modes["closed"].A[2, 2] == 0 and modes["open"].A[2, 2] != 0


def test_energy_states_are_the_momenta_and_volume(paper):
    ss = bondgraph.derive_state_space(paper, "open")
    assert ss.states == ["p_La", "p_J", "q_tank"] and ss.state_kind == "energy"
    # p = La i, p_J = J omega, q = Ch l: the energy model is T A_co T^-1.
    T = sympy.diag(La, J, Ch)
    co = bondgraph.derive_state_space(paper, "open", states="coenergy")
    assert _zero(ss.A - T * co.A * T.inv())
    assert _zero(ss.B - T * co.B)
    assert _zero(ss.C - co.C * T.inv())


@pytest.mark.parametrize("mode", ["open", "closed"])
def test_energy_and_coenergy_have_the_same_transfer_function(paper, mode):
    e = bondgraph.derive_state_space(paper, mode).transfer_function()
    c = bondgraph.derive_state_space(paper, mode, states="coenergy").transfer_function()
    assert _zero(e - c)


def test_closed_valve_mode_steady_state(paper):
    # Valve closed (paper mode 1): at rest dl/dt = r omega / Ch = 0, so the pump
    # stops (omega = 0), i = U/Ra, and the torque k i holds the head: l = k U/(Ra r).
    # The open-valve model is stable (all poles in the left half-plane).
    ss = bondgraph.derive_state_space(paper, "closed", states="coenergy")
    A, B, C, D = ss.to_numpy()
    dc = -C @ np.linalg.solve(A, B) + D
    p = {n: prm.value for n, prm in paper.parameters.items()}
    np.testing.assert_allclose(dc[:, 0], [1 / p["Ra"], 0, p["k"] / (p["Ra"] * p["r"])],
                               atol=1e-12, rtol=1e-9)
    A_open = bondgraph.derive_state_space(paper, "open", states="coenergy").to_numpy()[0]
    assert np.all(np.linalg.eigvals(A_open).real < 0)
