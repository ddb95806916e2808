"""Algebraic loops of resistive networks against a direct nodal-analysis solve.

The loop solver keeps large loop solutions nested (unexpanded); these tests
check the values numerically, at seeded random parameter values, against
numpy solving the nodal equations of the same circuit. Timing is left to
``benchmarks/bench_loops.py``.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import sympy

import bondgraph
from bondgraph.equations import SingularSystem, solve_linear
from bondgraph.model import symbol

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from bench_loops import resistive_ladder_yaml  # noqa: E402


def _nodal(G: np.ndarray, inject: np.ndarray) -> np.ndarray:
    return np.linalg.solve(G, inject)


def ladder_reference(n: int, p: dict[str, float]) -> tuple[float, float, float, float]:
    """(A, B, C, D) of the ladder from nodal analysis (q = charge of C, y = v1).

    Node k (1..n) is the 0-junction p{k}: series R0 from the source to node 1,
    shunt G{k} to ground at node k, series R{k} from node k to node k+1; node
    n+1 is the capacitor, vc = q/C. Current into C: (v_n - vc)/R{n}.
    """
    ser = [p["R0"]] + [p[f"R{k}"] for k in range(1, n + 1)]
    G = np.zeros((n, n))
    for k in range(n):
        G[k, k] = 1 / ser[k] + 1 / p[f"G{k + 1}"] + 1 / ser[k + 1]
        if k + 1 < n:
            G[k, k + 1] = G[k + 1, k] = -1 / ser[k + 1]
    from_u = np.zeros(n)
    from_u[0] = 1 / ser[0]
    from_vc = np.zeros(n)
    from_vc[-1] = 1 / ser[n]
    vu, vv = _nodal(G, from_u), _nodal(G, from_vc)   # node voltages per unit U, per unit vc
    Rn, Cv = ser[n], p["C"]
    return (vv[-1] - 1) / (Rn * Cv), vu[-1] / Rn, vv[0] / Cv, vu[0]


def _random_values(names, rng) -> dict[str, float]:
    return {k: float(rng.uniform(0.3, 5.0)) for k in names}


@pytest.mark.parametrize("n", range(1, 9))
def test_resistive_ladder_matches_nodal_analysis(n):
    model = bondgraph.loads(resistive_ladder_yaml(n))
    assert bondgraph.assign_causality(model).algebraic_loops or n == 0
    ss = bondgraph.derive_state_space(model)
    assert ss.states == ["q_C"] and ss.inputs == ["U"] and ss.outputs == ["v1"]
    rng = np.random.default_rng(1000 + n)
    for _ in range(5):
        values = _random_values(model.parameters, rng)
        A, B, C, D = ss.to_numpy(values)
        ref = ladder_reference(n, values)
        np.testing.assert_allclose([A[0, 0], B[0, 0], C[0, 0], D[0, 0]], ref, rtol=1e-9)


def test_ladder_results_are_exact_rational_functions():
    # Exactness, not only floats: the nested result of a 3-section ladder
    # equals the canonical one entry by entry.
    model = bondgraph.loads(resistive_ladder_yaml(3))
    ss = bondgraph.derive_state_space(model)
    rng = np.random.default_rng(7)
    values = {sympy.Symbol(k): sympy.Rational(int(rng.integers(1, 50)), int(rng.integers(1, 9)))
              for k in model.parameters}
    sub = {symbol(str(k)): v for k, v in values.items()}
    ref = ladder_reference(3, {str(k): float(v) for k, v in values.items()})
    got = [M[0, 0].xreplace(sub) for M in (ss.A, ss.B, ss.C, ss.D)]
    assert all(g.is_Rational for g in got)
    np.testing.assert_allclose([float(g) for g in got], ref, rtol=1e-12)


WHEATSTONE = """\
format: hybond/1
name: wheatstone
parameters:
  Rs: {value: 0.5}
  L: {value: 0.01}
  R1: {value: 1}
  R2: {value: 2}
  R3: {value: 3}
  R4: {value: 4}
  R5: {value: 5}
elements:
  U: {type: Se, value: 1}
  s0: {type: "1"}
  Rs: {type: R, value: Rs}
  L: {type: I, value: L}
  a: {type: "0"}
  b: {type: "0"}
  c: {type: "0"}
  ab: {type: "1"}
  ac: {type: "1"}
  bc: {type: "1"}
  R1: {type: R, value: R1}
  R2: {type: R, value: R2}
  R3: {type: R, value: R3}
  R4: {type: R, value: R4}
  R5: {type: R, value: R5}
  vb: {type: De}
bonds:
  - U -> s0
  - s0 -> Rs
  - s0 -> L
  - s0 -> a
  - a -> ab
  - ab -> R1
  - ab -> b
  - a -> ac
  - ac -> R2
  - ac -> c
  - b -> bc
  - bc -> R5
  - bc -> c
  - b -> R3
  - c -> R4
  - b -> vb
"""


def test_wheatstone_bridge_matches_nodal_analysis():
    model = bondgraph.loads(WHEATSTONE)
    assert bondgraph.assign_causality(model).algebraic_loops
    ss = bondgraph.derive_state_space(model)
    assert ss.states == ["p_L"] and ss.outputs == ["vb"]
    rng = np.random.default_rng(42)
    for _ in range(10):
        v = _random_values(model.parameters, rng)
        g = {k: 1 / v[k] for k in ("R1", "R2", "R3", "R4", "R5")}
        # Nodes a, b, c; a unit current injected into a gives the bridge's
        # input resistance v_a and the transfer v_b.
        G = np.array([[g["R1"] + g["R2"], -g["R1"], -g["R2"]],
                      [-g["R1"], g["R1"] + g["R3"] + g["R5"], -g["R5"]],
                      [-g["R2"], -g["R5"], g["R2"] + g["R4"] + g["R5"]]])
        va, vb, _ = _nodal(G, np.array([1.0, 0.0, 0.0]))
        # dp/dt = U - (Rs + va) i,  i = p/L;  y = vb i
        A, B, C, D = ss.to_numpy(v)
        np.testing.assert_allclose(A, [[-(v["Rs"] + va) / v["L"]]], rtol=1e-10)
        np.testing.assert_allclose(B, [[1.0]])
        np.testing.assert_allclose(C, [[vb / v["L"]]], rtol=1e-10)
        np.testing.assert_allclose(D, [[0.0]], atol=1e-14)


def test_balanced_bridge_output_is_exactly_zero():
    # R1 R4 = R2 R3: no current through R5 and vb = R3/(R1+R3) v_a; with the
    # values tied symbolically the result must still be exact.
    text = WHEATSTONE.replace("R4: {type: R, value: R4}", "R4: {type: R, value: R2*R3/R1}")
    ss = bondgraph.derive_state_space(bondgraph.loads(text))
    R1, R2, R3, L, Rs = (symbol(k) for k in ("R1", "R2", "R3", "L", "Rs"))
    va = (R1 + R3) * (R2 + R2 * R3 / R1) / (R1 + R3 + R2 + R2 * R3 / R1)
    assert sympy.simplify(ss.A[0, 0] + (Rs + va) / L) == 0
    assert sympy.simplify(ss.C[0, 0] - R3 / (R1 + R3) * va / L) == 0


def test_signal_loop_through_a_resistive_ladder():
    # A modulated source reading the current it drives through a 2-section
    # resistive ladder: signal and algebraic loop in one component.
    text = resistive_ladder_yaml(2).replace("U: {type: Se, value: 1}", "U: {type: MSe, value: K*(r - i)}")
    text = text.replace("parameters:\n", "parameters:\n  K: {value: 3}\n").replace(
        "elements:\n", "signals: [r]\nelements:\n")
    text = text.replace("  v1: {type: De}\n", "  v1: {type: De}\n  i: {type: Df}\n")
    text = text.replace("  - p1 -> v1\n", "  - p1 -> v1\n  - s0 -> i\n")
    model = bondgraph.loads(text)
    ss = bondgraph.derive_state_space(model)
    assert ss.inputs == ["r"] and ss.outputs == ["v1", "i"]
    rng = np.random.default_rng(3)
    for _ in range(5):
        v = _random_values(model.parameters, rng)
        K = v["K"]
        # Ladder seen from the source, with vc as a second source: the
        # source current is i = (U - v1)/R0 with U = K (r - i).
        ser = [v["R0"], v["R1"], v["R2"]]
        G = np.array([[1 / ser[0] + 1 / v["G1"] + 1 / ser[1], -1 / ser[1]],
                      [-1 / ser[1], 1 / ser[1] + 1 / v["G2"] + 1 / ser[2]]])
        vu = _nodal(G, np.array([1 / ser[0], 0.0]))       # per unit U
        vv = _nodal(G, np.array([0.0, 1 / ser[2]]))       # per unit vc
        # i = (U - vu0 U - vv0 vc)/R0 and U = K (r - i)
        a = (1 - vu[0]) / ser[0]
        U_r = K / (1 + K * a)
        U_vc = (K * vv[0] / ser[0]) / (1 + K * a)
        i_r, i_vc = a * U_r, a * U_vc - vv[0] / ser[0]
        vc_per_q = 1 / v["C"]
        A, B, C, D = ss.to_numpy(v)
        # dq/dt = (v2 - vc)/R2
        dv2 = vu[1] * U_vc + vv[1] - 1
        np.testing.assert_allclose(A, [[dv2 / ser[2] * vc_per_q]], rtol=1e-9)
        np.testing.assert_allclose(B, [[vu[1] * U_r / ser[2]]], rtol=1e-9)
        np.testing.assert_allclose(C, [[(vu[0] * U_vc + vv[0]) * vc_per_q], [i_vc * vc_per_q]],
                                   rtol=1e-9)
        np.testing.assert_allclose(D, [[vu[0] * U_r], [i_r]], rtol=1e-9)


def test_hidden_zero_pivot_falls_back_to_the_exact_solver():
    # 1 - c with c = (a+b)**2 - a**2 - 2ab - b**2 + 1 is not structurally zero
    # but vanishes identically: the modular proof fails, the exact solver
    # decides (singular here).
    a, b = symbol("a"), symbol("b")
    c = (a + b) ** 2 - a**2 - 2 * a * b - b**2 + 1
    x = ("e", "x")
    with pytest.raises(SingularSystem):
        solve_linear({x: {x: c, ("u", 0): 1}}, [x])
    # Regular but with a hidden zero diagonal: x = c x + y - t, y = x - s.
    y = ("e", "y")
    sol = solve_linear({x: {x: c, y: 1, ("u", 0): -1}, y: {x: 1, ("u", 1): -1}}, [x, y])
    assert sympy.simplify(sol[y][("u", 0)] - 1) == 0 and sympy.simplify(sol[x][("u", 1)] - 1) == 0


def test_non_rational_entries_use_the_exact_solver():
    # sqrt(a) is not evaluated by the modular proof; the exact path solves.
    a, b = symbol("a"), symbol("b")
    x, y = ("e", "x"), ("e", "y")
    sol = solve_linear({x: {y: sympy.sqrt(a), ("u", 0): 1}, y: {x: b, ("u", 1): 1}}, [x, y])
    assert sympy.simplify(sol[x][("u", 0)] - 1 / (1 - sympy.sqrt(a) * b)) == 0
