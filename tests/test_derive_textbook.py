"""Textbook systems against their published (hand-derived) state equations."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import sympy

import bondgraph
from bondgraph.model import symbol

FIXTURES = Path(__file__).parent / "fixtures" / "derive"
s = sympy.Symbol("s")


def sym(names: str):
    return [symbol(n) for n in names.split()]


def load(name: str, models_dir: Path | None = None):
    base = models_dir if models_dir is not None else FIXTURES
    return bondgraph.load(base / f"{name}.yaml")


def same(M, N) -> bool:
    M, N = sympy.Matrix(M), sympy.Matrix(N)
    return M.shape == N.shape and sympy.simplify(M - N) == sympy.zeros(*M.shape)


def rhs(ss) -> sympy.Matrix:
    """A x + B u over the state and input symbols (readable comparisons)."""
    x = sympy.Matrix(ss.state_symbols)
    u = sympy.Matrix(ss.input_symbols)
    return ss.A * x + ss.B * u


def test_series_rlc(models_dir):
    ss = bondgraph.derive_state_space(load("series_rlc", models_dir))
    R1, L1, C1 = sym("R1 L1 C1")
    assert ss.states == ["p_L1", "q_C1"] and ss.inputs == ["U"] and ss.outputs == ["i"]
    assert same(ss.A, [[-R1 / L1, -1 / C1], [1 / L1, 0]])
    assert same(ss.B, [[1], [0]]) and same(ss.C, [[1 / L1, 0]]) and same(ss.D, [[0]])
    G = ss.transfer_function(s)[0, 0]
    assert sympy.simplify(G - C1 * s / (L1 * C1 * s**2 + R1 * C1 * s + 1)) == 0
    # natural frequency 100 rad/s and damping 0.5 with the file's values
    eig = np.linalg.eigvals(ss.to_numpy()[0])
    assert np.allclose(np.abs(eig), 100) and np.allclose(-eig.real / np.abs(eig), 0.5)


def test_dc_motor_ctms(models_dir):
    ss = bondgraph.derive_state_space(load("dc_motor_inertia", models_dir))
    Ra, La, K, J, b = sym("Ra La K J b")
    assert ss.inputs == ["V", "TL"] and ss.outputs == ["i", "omega"]
    assert same(ss.A, [[-Ra / La, -K / J], [K / La, -b / J]])
    assert same(ss.B, [[1, 0], [0, -1]])          # the load torque draws power
    assert same(ss.C, [[1 / La, 0], [0, 1 / J]])
    G = ss.transfer_function(s)
    assert sympy.simplify(G[1, 0] - K / ((J * s + b) * (La * s + Ra) + K**2)) == 0
    # CTMS, DC Motor Speed: P(s) = 0.01 / (0.005 s^2 + 0.06 s + 0.1001)
    num, den = sympy.fraction(sympy.cancel(G[1, 0].xreplace(
        {Ra: 1, La: sympy.Rational(1, 2), K: sympy.Rational(1, 100), J: sympy.Rational(1, 100),
         b: sympy.Rational(1, 10)})))
    ratio = sympy.cancel(num / den * (sympy.Rational(5, 1000) * s**2 + sympy.Rational(6, 100) * s
                                      + sympy.Rational(1001, 10000)))
    assert ratio == sympy.Rational(1, 100)


def test_quarter_car(models_dir):
    ss = bondgraph.derive_state_space(load("quarter_car", models_dir))
    ms, mu, ks, bs, kt = sym("ms mu ks bs kt")
    q_kt, p_mu, q_ks, p_ms = ss.state_symbols
    (vr,) = ss.input_symbols
    assert ss.states == ["q_kt", "p_mu", "q_ks", "p_ms"]
    rel = p_mu / mu - p_ms / ms
    assert same(rhs(ss), [vr - p_mu / mu, kt * q_kt - ks * q_ks - bs * rel, rel,
                          ks * q_ks + bs * rel])
    assert same(ss.C * sympy.Matrix(ss.state_symbols), [p_ms / ms, kt * q_kt, ks * q_ks + bs * rel])
    A = ss.to_numpy()[0]
    freqs = sorted(np.abs(np.linalg.eigvals(A)))
    assert freqs[0] == pytest.approx(7.6, abs=0.3) and freqs[-1] == pytest.approx(71, abs=3)


def test_two_mass_spring_damper(models_dir):
    ss = bondgraph.derive_state_space(load("two_mass_spring_damper", models_dir))
    m1, m2, k1, k2, b1, b2 = sym("m1 m2 k1 k2 b1 b2")
    p1, q1, p2, q2 = ss.state_symbols
    (F,) = ss.input_symbols
    rel = p2 / m2 - p1 / m1
    assert same(rhs(ss), [-k1 * q1 - b1 * p1 / m1 + k2 * q2 + b2 * rel, p1 / m1,
                          F - k2 * q2 - b2 * rel, rel])
    # static check: constant F gives x1 = F/k1 and x2 - x1 = F/k2
    A, B, C, D = ss.to_numpy()
    x = -np.linalg.solve(A, B[:, 0] * 1.0)
    assert x[1] == pytest.approx(1 / 100) and x[3] == pytest.approx(1 / 50)


def test_rc_ladder():
    ss = bondgraph.derive_state_space(load("rc_ladder"), states="coenergy")
    R1, R2, C1, C2 = sym("R1 R2 C1 C2")
    v1, v2 = ss.state_symbols
    (U,) = ss.input_symbols
    # nodal analysis: C1 dv1/dt = (U - v1)/R1 - (v1 - v2)/R2, C2 dv2/dt = (v1 - v2)/R2
    assert same(rhs(ss), [((U - v1) / R1 - (v1 - v2) / R2) / C1, ((v1 - v2) / R2) / C2])
    assert same(ss.C, [[0, 1]])


def test_parallel_capacitors_reduce_to_one_state():
    model = load("parallel_capacitors")
    R, C1, C2 = sym("R C1 C2")
    co = bondgraph.derive_state_space(model, states="coenergy")
    assert co.states == ["e_C1"] and co.derivative_elements == ["C2"]
    assert same(co.A, [[-1 / (R * (C1 + C2))]]) and same(co.B, [[1 / (R * (C1 + C2))]])
    assert same(co.C, [[1], [-1 / R]]) and same(co.D, [[0], [1 / R]])
    en = bondgraph.derive_state_space(model)
    # q1 = C1 e: dq1/dt = C1 (U - e)/(R (C1 + C2))
    assert same(en.A, [[-1 / (R * (C1 + C2))]]) and same(en.B, [[C1 / (R * (C1 + C2))]])
    assert same(en.transfer_function(s), co.transfer_function(s))


def test_descriptor_form_keeps_the_coupling():
    model = load("parallel_capacitors")
    R, C1, C2 = sym("R C1 C2")
    ss = bondgraph.derive_state_space(model, states="coenergy", descriptor=True)
    # C1 de/dt = (U - e)/R - C2 de/dt  ->  (1 + C2/C1) de/dt = (U - e)/(R C1)
    assert same(ss.E, [[1 + C2 / C1]])
    assert same(ss.A, [[-1 / (R * C1)]]) and same(ss.B, [[1 / (R * C1)]])
    explicit = bondgraph.derive_state_space(model, states="coenergy")
    assert same(ss.E.inv() * ss.A, explicit.A) and same(ss.C, explicit.C)
    # Without derivative causality E is the identity.
    plain = bondgraph.derive_state_space(load("rc_ladder"), descriptor=True)
    assert plain.E == sympy.eye(2)


def test_series_inductors_reduce_to_one_state():
    ss = bondgraph.derive_state_space(load("series_inductors"), states="coenergy")
    R, L1, L2 = sym("R L1 L2")
    assert ss.states == ["f_L1"] and ss.derivative_elements == ["L2"]
    assert same(ss.A, [[-R / (L1 + L2)]]) and same(ss.B, [[1 / (L1 + L2)]])


def test_algebraic_loop_of_the_bridge():
    model = load("bridge")
    causality = bondgraph.assign_causality(model)
    assert causality.algebraic_loops, "the fixture must contain an algebraic loop"
    ss = bondgraph.derive_state_space(model, states="coenergy", causality=causality)
    R1, R2, R3, R5, C = sym("R1 R2 R3 R5 C")
    (vc,), (U,) = ss.state_symbols, ss.input_symbols
    vb = (U / R1 + vc / R5) / (1 / R1 + 1 / R3 + 1 / R5)
    assert same(rhs(ss), [((U - vc) / R2 + (vb - vc) / R5) / C])
    assert same(ss.C * sympy.Matrix([vc]) + ss.D * sympy.Matrix([U]), [vb])


def test_modulated_source_is_state_feedback():
    ss = bondgraph.derive_state_space(load("proportional_control"))
    R, L, Kp = sym("R L Kp")
    assert ss.inputs == ["r"]          # the modulated source is not an input
    assert same(ss.A, [[-(R + Kp) / L]]) and same(ss.B, [[Kp]])
    assert same(ss.C, [[1 / L]])


def test_signal_loop_is_solved():
    ss = bondgraph.derive_state_space(load("signal_loop"))
    R, K = sym("R K")
    assert ss.states == [] and ss.A.shape == (0, 0)
    assert same(ss.D, [[K / (R + K)]])


def test_switched_zero_junction_off_shorts_its_node():
    model = load("switched_zero")
    R1, R2, L, C = sym("R1 R2 L C")
    on = bondgraph.derive_state_space(model, "on")
    p, q = on.state_symbols
    (U,) = on.input_symbols
    assert same(rhs(on), [U - R1 * p / L - q / C, p / L - q / (R2 * C)])
    off = bondgraph.derive_state_space(model, "off")
    assert off.states == ["p_L"] and off.derivative_elements == ["C"]
    assert same(off.A, [[-R1 / L]]) and same(off.C, [[0]])


def test_input_derivative_in_a_state_free_path_is_fine():
    # Without the source-current detector nothing reads C's current C dU/dt.
    text = (FIXTURES / "source_on_capacitor.yaml").read_text()
    text = text.replace("  iU: {type: Df}\n", "").replace("  - s0 -> iU\n", "")
    ss = bondgraph.derive_state_space(bondgraph.loads(text))
    R, L = sym("R L")
    assert ss.states == ["p_L"] and same(ss.A, [[-R / L]]) and same(ss.B, [[1]])


TWO_PORT = """\
format: hybond/1
name: two_port
parameters:
  m: {value: 3}
  R: {value: 2}
  L: {value: 0.5}
  C: {value: 0.1}
elements:
  U:  {type: Se, value: 1}
  T:  {type: %s, value: m}
  %s
bonds:
  - U -> T
  - T -> j
  %s
"""


def test_transformer_receiving_the_source_effort():
    # Se -> TF(m) -> 1[L, R]: e_in = m e_out  ->  the 1-junction sees U/m.
    text = TWO_PORT % ("TF", "j: {type: '1'}\n  L: {type: I, value: L}\n  R: {type: R, value: R}",
                       "- j -> L\n  - j -> R")
    ss = bondgraph.derive_state_space(bondgraph.loads(text))
    m, R, L = sym("m R L")
    assert same(ss.A, [[-R / L]]) and same(ss.B, [[1 / m]])


def test_gyrator_receiving_both_efforts():
    # Se -> GY(m) -> 0[C, R]: GY gets U and the C's effort, f_out = U/m:
    #   dq/dt = U/m - q/(R C)
    text = TWO_PORT % ("GY", "j: {type: '0'}\n  C: {type: C, value: C}\n  R: {type: R, value: R}\n"
                             "  v: {type: De}", "- j -> C\n  - j -> R\n  - j -> v")
    model = bondgraph.loads(text)
    strokes = bondgraph.assign_causality(model).strokes
    assert strokes["b1"] == "T" and strokes["b2"] == "T"   # both strokes at the GY
    ss = bondgraph.derive_state_space(model)
    m, R, C = sym("m R C")
    assert same(ss.A, [[-1 / (R * C)]]) and same(ss.B, [[1 / m]]) and same(ss.C, [[1 / C]])


def test_modulated_flow_source_level_control():
    # Tank (C = area) filled by a pump commanded K (r - l), drained through R:
    #   dq/dt = K (r - q/C) - q/(R C)
    text = """\
format: hybond/1
name: level_control
parameters:
  K: {value: 2}
  C: {value: 1.5}
  R: {value: 4}
signals: [r]
elements:
  P:  {type: MSf, value: K*(r - l)}
  n:  {type: "0"}
  C:  {type: C, value: C}
  R:  {type: R, value: R}
  l:  {type: De}
bonds:
  - P -> n
  - n -> C
  - n -> R
  - n -> l
"""
    ss = bondgraph.derive_state_space(bondgraph.loads(text))
    K, C, R = sym("K C R")
    assert ss.inputs == ["r"]
    assert same(ss.A, [[-K / C - 1 / (R * C)]]) and same(ss.B, [[K]])


def test_expand_parameters_follows_chains():
    text = """\
format: hybond/1
name: chain
parameters:
  Rc: {value: Rb + Ra}
  Rb: {value: 3*Ra}
  Ra: {value: 2}
  L:  {value: 1}
elements:
  U: {type: Se, value: 1}
  j: {type: "1"}
  R: {type: R, value: Rc}
  L: {type: I, value: L}
bonds: [U -> j, j -> R, j -> L]
"""
    model = bondgraph.loads(text)
    Ra, Rc, L = sym("Ra Rc L")
    assert bondgraph.derive_state_space(model).A[0, 0] == -Rc / L
    assert bondgraph.derive_state_space(model, expand_parameters=True).A[0, 0] == -4 * Ra / L
    assert bondgraph.derive_state_space(model).to_numpy()[0][0, 0] == pytest.approx(-8.0)


def test_two_tanks_valve_adjacent_switched_junctions():
    model = load("two_tanks_valve")
    C1, C2, Rv, Ro = sym("C1 C2 Rv Ro")
    op = bondgraph.derive_state_space(model, "open", states="coenergy")
    e1, e2 = op.state_symbols
    (Q,) = op.input_symbols
    assert same(rhs(op), [(Q - (e1 - e2) / Rv) / C1, ((e1 - e2) / Rv - e2 / Ro) / C2])
    cl = bondgraph.derive_state_space(model, "closed", states="coenergy")
    assert same(rhs(cl), [Q / C1, -e2 / (Ro * C2)])
