"""Inputs that are functions of time: integrated between samples on the linear path."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import quad_vec, solve_ivp

import bondgraph as bg
from bondgraph.smooth_inputs import NODES, node_gains, poly_propagator

ROOT = Path(__file__).resolve().parents[1]

# The BondGraphs.jl RC: U -> 1(R) -> 0(C), tau = R C = 1 s.
RC = """
format: hybond/1
name: rc
parameters: {R: 2, C: 0.5}
elements:
  U: {type: Se, value: 1}
  s: {type: "1"}
  R: {type: R, value: R}
  n: {type: "0"}
  C: {type: C, value: C}
  uc: {type: De}
bonds: [U -> s, s -> R, s -> n, n -> C, n -> uc]
"""


def test_node_gains_integrate_a_quadratic_exactly():
    # x' = A x + B u(t), u a quadratic: the gains reproduce the variation-of-
    # constants integral computed by adaptive quadrature
    rng = np.random.default_rng(1)
    A, B = rng.normal(size=(3, 3)) - 2 * np.eye(3), rng.normal(size=(3, 2))
    c = rng.normal(size=(3, 2))
    h = 0.3
    u = lambda s: c[0] + c[1] * (s / h) + c[2] * (s / h) ** 2  # noqa: E731
    Phi, G = node_gains(A, B, h)
    got = np.einsum("inp,ip->n", G, np.array([u(sg * h) for sg in NODES]))
    want, _ = quad_vec(lambda s: scipy.linalg.expm(A * (h - s)) @ B @ u(s), 0.0, h, epsabs=1e-14)
    np.testing.assert_allclose(Phi, scipy.linalg.expm(A * h), rtol=1e-12)
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-13)
    # constant input: the zero-order hold's Gamma
    Gam = np.linalg.solve(A, (Phi - np.eye(3)) @ B)
    np.testing.assert_allclose(G.sum(axis=0), Gam, rtol=1e-12, atol=1e-14)
    # the inter-sample propagator ends where the step does
    x0 = rng.normal(size=3)
    nodes = np.array([u(sg * h) for sg in NODES])
    state, inp = poly_propagator(A, B, h, x0, nodes)
    np.testing.assert_allclose(state(h), Phi @ x0 + got, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(inp(0.1), u(0.1), rtol=1e-12)


@pytest.mark.parametrize("dt", [1e-2, 0.1])
def test_rc_driven_by_cos_matches_solve_ivp(dt):
    # the case: held per sample, the error was 5.6e-3 at dt = 1e-2
    tr = bg.simulate(bg.loads(RC), 10.0, dt, inputs={"U": np.cos})
    ref = solve_ivp(lambda t, x: np.cos(t) - x, (0.0, 10.0), [0.0], t_eval=tr.t,
                    method="DOP853", rtol=1e-12, atol=1e-13)
    assert np.abs(tr.x[:, 0] - ref.y[0]).max() < 1e-6
    np.testing.assert_allclose(tr.u[:, 0], np.cos(tr.t))


def test_step_profiles_and_arrays_stay_held():
    m = bg.loads(RC)
    t = np.arange(101) * 0.05
    held = lambda s: np.where(np.asarray(s) < 2.0, 1.0, -1.0)  # noqa: E731
    held.steps = [(0.0, 1.0), (2.0, -1.0)]  # a scenario's steps: profile
    a = bg.simulate(m, 5.0, 0.05, inputs={"U": held})
    b = bg.simulate(m, 5.0, 0.05, inputs={"U": held(t)})
    np.testing.assert_array_equal(a.x, b.x)
    # a plain function with its jump on a sample: the interior nodes see one
    # value per step, so it is integrated as held (to rounding)
    c = bg.simulate(m, 5.0, 0.05, inputs={"U": lambda s: np.where(np.asarray(s) < 2.0, 1.0, -1.0)})
    np.testing.assert_allclose(c.x, b.x, rtol=1e-12, atol=1e-14)


def _hybrid_reference(u, t_end):
    """The paper's two modes under u(t), switched at l = 1.5 (up) / 0.8 (down), by solve_ivp."""
    from test_simulate import paper_matrices

    t, x, mode, events, pieces = 0.0, np.zeros(3), "closed", [], []
    while t < t_end:
        A, B = paper_matrices(mode)
        ev = (lambda t, x: x[2] - 1.5) if mode == "closed" else (lambda t, x: x[2] - 0.8)
        ev.direction, ev.terminal = (1 if mode == "closed" else -1), True
        sol = solve_ivp(lambda t, x: A @ x + B[:, 0] * u(t), (t, t_end), x, events=ev,
                        method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True, max_step=0.01)
        pieces.append((t, sol.t[-1], sol.sol))
        t, x = sol.t[-1], sol.y[:, -1]
        if sol.status == 1:
            mode = "open" if mode == "closed" else "closed"
            events.append(t)
    return events, pieces


def test_switched_system_with_a_sinusoidal_input_matches_solve_ivp():
    # switches located inside steps under a varying input (coarse dt = 10 ms)
    u = lambda t: 48.0 + 12.0 * np.sin(2.0 * t)  # noqa: E731
    tr = bg.simulate(bg.load(ROOT / "models" / "dc_motor_pump_tank.yaml"), 8.0, 1e-2,
                     inputs={"U": u})
    events, pieces = _hybrid_reference(u, 8.0)
    assert len(events) >= 3
    np.testing.assert_allclose([e[0] for e in tr.events], events, atol=1e-6)
    want = np.empty_like(tr.x)
    for k, tk in enumerate(tr.t):
        for a, b, sol in pieces:
            if a <= tk <= b:
                want[k] = sol(tk)
                break
    scale = np.abs(want).max(axis=0)
    assert (np.abs(tr.x - want).max(axis=0) / scale).max() < 1e-6
