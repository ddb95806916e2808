"""The numeric derivation path against the symbolic one (bondgraph.numeric.derive_numeric).

Same model, same mode, same state kind: the float matrices of
``derive_numeric`` equal ``derive_state_space(...).to_numpy()`` (1e-9
relative) on every bundled model and mode, on meshed RC grids (one algebraic
loop over the whole grid), on random series-parallel networks (algebraic
loops, derivative causality, random bond orientations) and under parameter
overrides; singular loops are refused in both.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bondgraph as bg
from bondgraph.errors import DerivationError, HybondError
from bondgraph.numeric import derive_numeric

sys.path.insert(0, str(Path(__file__).parent))
from _rc_grid import rc_grid  # noqa: E402
from test_derive_random import S_POINTS, _Builder, impedance, trees  # noqa: E402

MODELS = sorted((Path(__file__).resolve().parents[1] / "models").glob("*.yaml"))


def assert_equal_paths(model, mode=None, states="energy", parameters=None):
    sym = bg.derive_state_space(model, mode, states=states)
    num = derive_numeric(model, mode, states=states, parameters=parameters)
    assert num.states == sym.states and num.inputs == sym.inputs and num.outputs == sym.outputs
    assert num.state_elements == sym.state_elements and num.mode == sym.mode
    np.testing.assert_array_equal(num.u0, sym.u0)
    for a, b in zip(num.to_numpy(), sym.to_numpy(parameters)):
        assert a.shape == b.shape
        scale = max(np.abs(b).max(initial=0.0), 1e-300)
        assert np.abs(a - b).max(initial=0.0) <= 1e-9 * scale
    return num


@pytest.mark.parametrize("path", MODELS, ids=[p.stem for p in MODELS])
def test_bundled_models_every_mode(path):
    model = bg.load(path)
    done = 0
    for mode in model.modes:
        for states in ("energy", "coenergy"):
            try:
                bg.derive_state_space(model, mode, states=states)
            except HybondError:
                with pytest.raises(HybondError):
                    derive_numeric(model, mode, states=states)
                continue
            assert_equal_paths(model, mode, states)
            done += 1
    # A nonlinear model (laws, MTF/MGY) has no linear state space on either
    # path: both refuse it in every mode, which the loop has checked.
    from bondgraph.nonlinear import is_nonlinear
    assert done or is_nonlinear(model)


@pytest.mark.parametrize("r", [1, 2, 3])
def test_rc_grids(r):
    model = bg.loads(rc_grid(r, seed=r))
    num = assert_equal_paths(model)
    assert num.A.shape == (r * r, r * r)
    if r < 3:  # the symbolic path takes seconds from r = 3 on
        assert_equal_paths(model, states="coenergy")


def test_rc_grid_against_nodal_analysis():
    # 2 x 2 grid: node voltages from the conductance matrix, independently of any bond graph
    model = bg.loads(rc_grid(2, seed=7))
    p = {k: v.value for k, v in model.parameters.items()}
    num = derive_numeric(model, states="coenergy")
    nodes = [f"{i}_{j}" for i in range(2) for j in range(2)]
    links = [("0_0", "0_1", "h_0_0"), ("1_0", "1_1", "h_1_0"), ("0_0", "1_0", "v_0_0"),
             ("0_1", "1_1", "v_0_1")]
    G = np.zeros((4, 4))
    for a, b, name in links:
        g = 1.0 / p[f"Rl_{name}"]
        ia, ib = nodes.index(a), nodes.index(b)
        G[ia, ia] += g
        G[ib, ib] += g
        G[ia, ib] -= g
        G[ib, ia] -= g
    gg = np.array([1.0 / p[f"Rg_{c}"] for c in nodes])
    G += np.diag(gg)
    G[0, 0] += 1.0 / p["Rs"]
    # node voltages v = G^-1 (gg * e_C + [U/Rs, 0, 0, 0]); de_C/dt = gg (v - e_C) / C
    Cs = np.array([p[f"C_{c}"] for c in nodes])
    Gi = np.linalg.inv(G)
    A = (gg[:, None] * (Gi * gg[None, :]) - np.diag(gg)) / Cs[:, None]
    B = (gg * Gi[:, 0] / p["Rs"] / Cs)[:, None]
    np.testing.assert_allclose(num.A, A, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(num.B, B, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(num.C, Gi[3:4] * gg[None, :], rtol=1e-12, atol=1e-14)


def test_parameter_overrides_and_derived_parameters():
    paper = bg.load(MODELS[[p.stem for p in MODELS].index("dc_motor_pump_tank")])
    for mode in paper.modes:
        assert_equal_paths(paper, mode, "coenergy", parameters={"R": 2e4, "Ra": 3.0})


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tree=trees, flips=st.data())
def test_random_networks(tree, flips):
    model = _Builder(flips).build(tree)
    for states in ("energy", "coenergy"):
        num = assert_equal_paths(model, states=states)
    A, B, C, D = num.to_numpy()
    n = A.shape[0]
    got = [(C @ np.linalg.solve(s * np.eye(n) - A, B) + D)[0, 0] if n else D[0, 0]
           for s in S_POINTS]
    np.testing.assert_allclose(got, [1 / (2 + impedance(tree, s)) for s in S_POINTS],
                               rtol=1e-8, atol=1e-12)


def test_singular_loop_is_refused_by_both():
    text = """format: hybond/1
name: parallel_sources
elements:
  U1: {type: Se, value: 1}
  U2: {type: Se, value: 2}
  j: {type: "0"}
  R: {type: R, value: 1}
bonds: [U1 -> j, U2 -> j, j -> R]
"""
    model = bg.loads(text)
    with pytest.raises(HybondError):
        bg.derive_state_space(model)
    with pytest.raises(HybondError):
        derive_numeric(model)


def test_to_numpy_with_other_values_derives_again():
    model = bg.loads(rc_grid(2))
    num = derive_numeric(model)
    other = {"Rg_0_0": 7.0, "C_1_1": 0.25}
    for a, b in zip(num.to_numpy(other), bg.derive_state_space(model).to_numpy(other)):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-15)
    A, *_ = num.to_numpy()
    A[0, 0] = 99.0
    assert num.A[0, 0] != 99.0


def test_simulator_runs_on_the_numeric_derivation():
    from bondgraph.simulation import Simulator

    paper = bg.load(MODELS[[p.stem for p in MODELS].index("dc_motor_pump_tank")])
    ref = Simulator(paper, 1e-3).run(10.0)
    fast = Simulator(paper, 1e-3, derive=derive_numeric, parameters={"Ra": 4.0}).run(10.0)
    assert [e[1:] for e in fast.events] == [e[1:] for e in ref.events]
    np.testing.assert_allclose([e[0] for e in fast.events], [e[0] for e in ref.events], atol=1e-9)
    np.testing.assert_allclose(fast.x, ref.x, rtol=1e-9, atol=1e-9)


def test_singular_numbers_raise_derivation_error():
    # Rl = -Rg makes a 1 x 1 mesh singular at these numbers only
    model = bg.loads(rc_grid(1))
    p = {k: v.value for k, v in model.parameters.items()}
    with pytest.raises(DerivationError):
        derive_numeric(model, parameters={"Rg_0_0": -p["Rs"]})
