"""Sim3Tanks (e-controls/Sim3Tanks, MIT) bundled as models/sim3tanks.yaml.

References written here from the published MATLAB sources, independently of
hybond: the default linear model (``@Sim3Tanks/getDefaultLinearModel.m``) and
the flow equations with their 8 regimes at h0 (``sysFlowRates.m``,
``sysDynamicModel.m``), integrated with scipy's solve_ivp.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import scipy.integrate

import bondgraph

MODEL = Path(__file__).resolve().parent.parent / "models" / "sim3tanks.yaml"

# defaultPhysicalParam.m
Rtank, Hmax, Rpipe, h0, mu, g, Qmin, Qmax = 5, 50, 0.6, 30, 1, 981, 0, 120
Sc = math.pi * Rtank ** 2
S = math.pi * Rpipe ** 2
Beta = mu * S * math.sqrt(2 * g)


def default_linear_model(x1op: float):
    """getDefaultLinearModel.m, line by line."""
    x2op, x3op = x1op, 0.8 * x1op
    u1op = (Beta / Qmax) * math.sqrt(x1op / 5)
    X13, X23 = x1op - x3op, x2op - x3op
    Q13op = Beta * math.copysign(1, X13) * math.sqrt(abs(X13))
    Q23op = Beta * math.copysign(1, X23) * math.sqrt(abs(X23))
    Q3op = Beta * math.sqrt(x3op)
    a11 = -(1 / math.sqrt(abs(X13))) * (X13 / abs(X13))
    a22 = -(1 / math.sqrt(abs(X23))) * (X23 / abs(X23))
    a33 = -(1 / math.sqrt(x3op)) + a11 + a22
    A = (Beta / (2 * Sc)) * np.array([[a11, 0, -a11], [0, a22, -a22], [-a11, -a22, a33]])
    B = (1 / Sc) * np.array([[Qmax, 0], [0, Qmax], [0, 0]])
    C = np.vstack([[[1, 0, 0], [0, 1, 0]],
                   (Beta / 2) * np.array([[-a11, 0, a11], [0, -a22, a22],
                                          [0, 0, 1 / math.sqrt(x3op)]])])
    return (np.array([x1op, x2op, x3op]), np.array([u1op, u1op]),
            np.array([x1op, x2op, Q13op, Q23op, Q3op]), A, B, C)


@pytest.fixture(scope="module")
def model():
    return bondgraph.load(MODEL)


@pytest.mark.parametrize("x1op", [25.0])
def test_equilibrium_and_linearisation_reproduce_get_default_linear_model(model, x1op):
    x, u, y, A, B, C = default_linear_model(x1op)
    eqs = bondgraph.derive_equations(model, "default", states="coenergy")
    assert eqs.states == ["e_T1", "e_T2", "e_T3"] and eqs.inputs == ["u1", "u2", "u3"]
    uu = [u[0], u[1], 0.0]
    op = bondgraph.equilibrium(model, "default", uu, states="coenergy",
                               x_guess=[10.0, 10.0, 5.0], equations=eqs)
    np.testing.assert_allclose(op.x, x, rtol=1e-9)
    ss = bondgraph.linearize(model, "default", op.x, uu, states="coenergy", equations=eqs)
    Ah, Bh, Ch, Dh = (np.asarray(M, dtype=float) for M in ss.to_numpy())
    rows = [ss.outputs.index(n) for n in ("h1", "h2", "Q13", "Q23", "Q3")]
    np.testing.assert_allclose(Ah, A, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(Bh[:, :2], B, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(Ch[rows], C, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(Dh[rows][:, :2], 0.0, atol=1e-12)
    np.testing.assert_allclose(ss.operating_point.y[rows], y, rtol=1e-9)
    # The linear model goes to python-control unchanged.
    import control
    sys_ = ss.to_control()
    assert np.all(np.real(control.poles(sys_)) < 0)


def test_nonlinear_derivation_refused_as_state_space(model):
    with pytest.raises(bondgraph.DerivationError, match="nonlinear.*linearize"):
        bondgraph.derive_state_space(model)


def test_modes_lint_clean(model):
    from bondgraph.lint import lint_model
    assert [d for d in lint_model(model) if d.severity == "error"] == []


# -- nonlinear simulation against an independent integration of sysFlowRates.m --


def _flows(x, K):
    h1, h2, h3 = x

    def sq(d):
        return math.copysign(1.0, d) * math.sqrt(abs(d)) if d != 0 else 0.0
    if h1 <= h0 and h2 <= h0 and h3 <= h0:
        Qa = Qb = 0.0
    elif h1 <= h0 and h2 <= h0 and h3 > h0:
        Qa, Qb = K[3] * Beta * sq(h0 - h3), K[4] * Beta * sq(h0 - h3)
    elif h1 <= h0 and h2 > h0 and h3 <= h0:
        Qa, Qb = 0.0, K[4] * Beta * sq(h2 - h3)
    elif h1 <= h0 and h2 > h0 and h3 > h0:
        Qa, Qb = K[3] * Beta * sq(h0 - h3), K[4] * Beta * sq(h2 - h3)
    elif h1 > h0 and h2 <= h0 and h3 <= h0:
        Qa, Qb = K[3] * Beta * sq(h1 - h0), 0.0
    elif h1 > h0 and h2 <= h0 and h3 > h0:
        Qa, Qb = K[3] * Beta * sq(h1 - h3), K[4] * Beta * sq(h0 - h3)
    elif h1 > h0 and h2 > h0 and h3 <= h0:
        Qa, Qb = K[3] * Beta * sq(h1 - h0), K[4] * Beta * sq(h2 - h0)
    else:
        Qa, Qb = K[3] * Beta * sq(h1 - h3), K[4] * Beta * sq(h2 - h3)
    Q13, Q23 = K[5] * Beta * sq(h1 - h3), K[6] * Beta * sq(h2 - h3)
    Q1, Q2, Q3 = (K[7] * Beta * math.sqrt(abs(h1)), K[8] * Beta * math.sqrt(abs(h2)),
                  K[9] * Beta * math.sqrt(abs(h3)))
    return Qa, Qb, Q13, Q23, Q1, Q2, Q3


def _reference(u1, u2, K3, grid, x0):
    def sat(v):
        return min(max(v, Qmin), Qmax)

    def rhs(t, x, K):
        Qa, Qb, Q13, Q23, Q1, Q2, Q3 = _flows(x, K)
        q1in, q2in = K[0] * sat(Qmax * u1(t)), K[1] * sat(Qmax * u2)
        return [(q1in - Qa - Q13 - Q1) / Sc, (q2in - Qb - Q23 - Q2) / Sc,
                (Q13 + Q23 + Qa + Qb - Q3) / Sc]
    # Valves [Kp1 Kp2 Kp3 Ka Kb K13 K23 K1 K2 K3]: default, then a and b opened at
    # t = 2, then a, b closed and K1 leaking (0.2) at t = 12.
    phases = [(0.0, 2.0, [1, 1, 0, 0, 0, 1, 1, 0, 0, K3]),
              (2.0, 12.0, [1, 1, 0, 1, 1, 1, 1, 0, 0, K3]),
              (12.0, grid[-1], [1, 1, 0, 0, 0, 1, 1, 0.2, 0, K3])]
    out, x = [], list(x0)
    for a, b, K in phases:
        te = grid[(grid >= a - 1e-12) & (grid <= b + 1e-12)]
        sol = scipy.integrate.solve_ivp(rhs, (a, b), x, args=(K,), t_eval=te, method="DOP853",
                                        rtol=1e-12, atol=1e-12)
        out.append(sol.y.T if a == 0 else sol.y.T[1:])
        x = sol.y[:, -1]
    return np.vstack(out)


def test_simulation_matches_the_published_equations_across_regimes_and_valves(model):
    text = MODEL.read_text() + (
        "automaton:\n  initial: default\n  transitions:\n"
        "    - {from: default, to: pipes_ab, when: \"t >= 2\"}\n"
        "    - {from: pipes_ab, to: leak_T1, when: \"t >= 12\"}\n")
    m = bondgraph.loads(text, file="sim3tanks_timed.yaml")

    def u1(t):
        return 0.7 + 0.2 * np.sin(0.5 * t)    # integrated as a function of time
    grid = np.arange(65) * 0.25
    x0 = {"e_T1": 40.0, "e_T2": 25.0, "e_T3": 20.0}
    tr = bondgraph.simulate(m, 16.0, 0.25, x0=x0, inputs={"u1": u1, "u2": 0.9},
                            parameters={"K3": 0.55})
    assert [(round(t, 12), a, b) for t, a, b in tr.events] == [
        (2.0, "default", "pipes_ab"), (12.0, "pipes_ab", "leak_T1")]
    ref = _reference(u1, 0.9, 0.55, grid, [40.0, 25.0, 20.0])
    # The run crosses the pipe height h0: tanks 2 and 3 change flow regime.
    assert (np.diff(np.sign(ref[:, 1] - h0)) != 0).any()
    assert (np.diff(np.sign(ref[:, 2] - h0)) != 0).any()
    assert tr.state_names == ["e_T1", "e_T2", "e_T3"]
    np.testing.assert_allclose(tr.x, ref, rtol=1e-6)
    # Outputs are the flows of the published equations at the samples.
    k = 36
    Qa, Qb, Q13, Q23, Q1, Q2, Q3 = _flows(ref[k], [1, 1, 0, 1, 1, 1, 1, 0, 0, 0.55])
    y = dict(zip(tr.output_names, tr.y[k]))
    assert tr.mode[k] == "pipes_ab"
    np.testing.assert_allclose([y["Q13"], y["Q23"], y["Q3"], y["Qa"], y["Qb"]],
                               [Q13, Q23, Q3, Qa, Qb], rtol=1e-6)


@pytest.mark.parametrize("name", ["h1_offset", "leak_K1", "block_K13"])
def test_fault_scenarios(name):
    from bondgraph.scenario import load_scenario
    sc = load_scenario(MODEL.parent / "scenarios" / "sim3tanks" / f"{name}.yaml")
    tr = sc.run()
    before, after = tr.t < 30.0, tr.t > 30.0
    # At the default operating point the levels stay put until the fault.
    np.testing.assert_allclose(tr.x[before], np.broadcast_to(tr.x[0], tr.x[before].shape),
                               atol=1e-5)
    if name == "h1_offset":
        d = tr.y_measured[:, 0] - tr.y[:, 0]
        assert abs(d[after].mean() - 2.0) < 0.05 and np.allclose(tr.x[-1], tr.x[0], atol=1e-5)
    elif name == "leak_K1":
        assert set(tr.flow_mode[after]) == {"default[v1=on]"} and tr.x[-1, 0] < 20.0
    else:
        assert tr.x[-1, 0] > 40.0 and tr.x[-1, 0] < Hmax


def test_linearised_modes_feed_an_observer_bank(model):
    # linearize_all_modes -> ObserverBank on deviations about the default
    # mode's operating point, run on the nonlinear simulation: the default
    # mode explains the data, a 1 cm bias on h1 fires r(default, h1)
    from bondgraph.faults import SensorBias
    from diagnosis import ObserverBank

    x, u, _, _, _, _ = default_linear_model(25.0)
    u0 = {"u1": u[0], "u2": u[1], "u3": 0.0}
    lin = bondgraph.linearize_all_modes(model, u0, states="coenergy",
                                        modes=["default", "leak_T1", "clog_13"])
    assert set(lin) == {"default", "leak_T1", "clog_13"}
    op = lin["default"].operating_point
    np.testing.assert_allclose(op.x, x, rtol=1e-9)
    dt = 0.5
    u1 = lambda t: u[0] * (1.0 + 0.05 * np.sin(0.1 * t))  # noqa: E731
    tr = bondgraph.simulate(model, 120.0, dt, x0=dict(zip(op.states, op.x)), mode0="default",
                            inputs={"u1": u1, "u2": u[1], "u3": 0.0},
                            faults=[SensorBias("h1", start=80.0, offset=1.0)])
    assert set(tr.mode) == {"default"}
    bank = ObserverBank(lin, dt=dt)
    du = tr.u - op.u
    dy = tr.y_measured[:, [tr.output_names.index(o) for o in bank.output_names]] - \
        op.y[[list(op.outputs).index(o) for o in bank.output_names]]
    R = np.abs(bank.residuals(tr.t, du, dy))            # (N, M, m)
    quiet = (tr.t > 20.0) & (tr.t < 80.0)
    i, j = bank.mode_names.index("default"), bank.output_names.index("h1")
    per_mode = R[quiet].mean(axis=(0, 2))
    assert int(np.argmin(per_mode)) == i and per_mode[i] < 0.1 * min(
        v for k, v in enumerate(per_mode) if k != i)
    after = tr.t > 85.0
    assert R[after, i, j].max() > 10 * R[quiet, i, j].max()
