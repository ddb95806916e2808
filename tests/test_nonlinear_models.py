"""The bundled nonlinear models beside Sim3Tanks: simulated against solve_ivp of the
equations written in their headers (by hand, not derived)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import scipy.integrate

import bondgraph

MODELS = Path(__file__).resolve().parent.parent / "models"


def _run(name, rhs, x0, t_end, dt, inputs, states="coenergy"):
    m = bondgraph.load(MODELS / name)
    tr = bondgraph.simulate(m, t_end, dt, x0=x0, inputs=inputs, states=states)
    grid = np.arange(round(t_end / dt) + 1) * dt
    ref = scipy.integrate.solve_ivp(rhs, (0, t_end), list(x0.values()), t_eval=grid,
                                    method="LSODA", rtol=1e-11, atol=1e-12)
    return tr, ref.y.T


def test_hydraulic_servo_matches_its_equations():
    Ps, Cd, Cl, V, beta, Ap, m, k, b = 1e7, 2e-6, 1e-9, 1e-4, 1.4e9, 2e-3, 20, 2e5, 2e3

    def xv(t):
        return 1e-3 * (1 + 0.5 * math.sin(20 * t))

    def sq(d):
        return math.copysign(math.sqrt(abs(d)), d)

    def rhs(t, x):
        p, v, F = x   # F = k x_spring (the spring's effort, its co-energy state)
        return [(Cd * xv(t) * sq(Ps - p) - Cl * sq(p) - Ap * v) / (V / beta),
                (Ap * p - F - b * v) / m, k * v]
    tr, ref = _run("hydraulic_servo.yaml", rhs, {"e_oil": 1e5, "f_mass": 0.0, "e_spring": 0.0},
                   0.05, 1e-3, {"xv": xv})
    assert tr.state_names == ["e_oil", "f_mass", "e_spring"]
    scale = np.abs(ref).max(axis=0)
    np.testing.assert_allclose(tr.x / scale, ref / scale, atol=1e-6)


def test_cvt_with_coulomb_friction_matches_its_equations():
    J1, b1, n0, a, J2, Fc, w0, b2, kt, T = 0.01, 0.002, 2.0, 0.5, 0.2, 0.3, 0.05, 0.01, 5.0, 0.5

    def r(t):
        return 0.5 * math.sin(3 * t)

    def rhs(t, x):
        w1, tq, w2 = x    # tq = kt th, the shaft torque (co-energy state of the spring)
        n = n0 * (1 + a * r(t))
        return [(T - b1 * w1 - n * tq) / J1, kt * (n * w1 - w2),
                (tq - Fc * math.tanh(w2 / w0) - b2 * w2) / J2]
    tr, ref = _run("cvt_friction.yaml", rhs, {"f_shaft": 0.0, "e_torsion": 0.0, "f_load": 0.0},
                   3.0, 0.01, {"r": r})
    scale = np.abs(ref).max(axis=0)
    np.testing.assert_allclose(tr.x / scale, ref / scale, atol=1e-6)
    # The friction changes sign with the load speed: the Coulomb regime is crossed.
    assert (np.diff(np.sign(ref[:, 2])) != 0).any()


@pytest.mark.parametrize("name", ["hydraulic_servo.yaml", "cvt_friction.yaml"])
def test_linearisation_at_the_equilibrium_is_stable(name):
    m = bondgraph.load(MODELS / name)
    u = {"hydraulic_servo.yaml": [1e7, 1e-3], "cvt_friction.yaml": [0.5, 0.2]}[name]
    op = bondgraph.equilibrium(m, u=u, states="coenergy", x_guess=[1.0] * 3)
    assert op.residual < 1e-6 * (1 + np.abs(op.x).max())
    ss = bondgraph.linearize(m, x0=op.x, u0=u, states="coenergy")
    A = np.asarray(ss.to_numpy()[0], dtype=float)
    assert np.all(np.linalg.eigvals(A).real < 0)
