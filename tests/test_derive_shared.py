"""Large loops in shared form (bondgraph.shared_elimination): exact, and equal to the other paths.

The shared form writes a loop's solution over named auxiliaries; these tests
check it against the nested solve of the same loop (``shared=False``, the
path small models keep), against the float derivation (``derive_numeric``)
at random positive parameter values, and symbolically through transfer
functions of random networks. Timing is ``benchmarks/bench_grid.py``'s.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import sympy
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bondgraph as bg
from bondgraph.numeric import derive_numeric
from bondgraph.shared_elimination import SHARED_MIN_UNKNOWNS

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _rc_grid import rc_grid  # noqa: E402
from test_derive_random import S_POINTS, _Builder, frequency_response, impedance, trees  # noqa: E402


def _close(got, want, rtol=1e-9):
    for a, b in zip(got, want):
        assert a.shape == b.shape
        scale = max(np.abs(b).max(initial=0.0), 1e-300)
        assert np.abs(a - b).max(initial=0.0) <= rtol * scale


def _random_values(model, seed):
    rng = np.random.default_rng(seed)
    return {n: float(rng.uniform(0.2, 5.0)) for n, p in model.parameters.items() if not p.derived}


@pytest.mark.parametrize("r", [2, 3])
def test_grid_equals_the_nested_solve(r):
    model = bg.loads(rc_grid(r, seed=r))
    shared = bg.derive_state_space(model, shared=True)
    nested = bg.derive_state_space(model, shared=False)
    assert shared.aux and not nested.aux
    for seed in range(3):
        values = _random_values(model, seed)
        _close(shared.to_numpy(values), nested.to_numpy(values))


@pytest.mark.parametrize("r", [4, 5])
def test_larger_grids_equal_the_numeric_path(r):
    model = bg.loads(rc_grid(r, seed=r))
    ss = bg.derive_state_space(model)     # default: the grid's loop is large, shared form
    assert ss.aux and ss.A.shape == (r * r, r * r)
    for seed in range(2):
        values = _random_values(model, seed)
        _close(ss.to_numpy(values), derive_numeric(model, parameters=values).to_numpy())
    # the entries are small expressions over auxiliaries, which read only earlier ones
    aux = {w for w, _ in ss.aux}
    seen: set = set()
    for w, body in ss.aux:
        assert body.free_symbols & aux <= seen
        seen.add(w)
    assert max(sympy.count_ops(v) for v in ss.A.todok().values()) < 20


def test_small_models_keep_their_expressions():
    # loops at most SHARED_MIN_UNKNOWNS unknowns: the nested solve, as before
    root = Path(__file__).resolve().parents[1] / "models"
    paper = bg.load(root / "dc_motor_pump_tank.yaml")
    for mode in paper.modes:
        default = bg.derive_state_space(paper, mode)
        nested = bg.derive_state_space(paper, mode, shared=False)
        assert not default.aux
        assert default.A == nested.A and default.B == nested.B and default.C == nested.C
    small = bg.loads(rc_grid(2))
    n_loop = len(bg.assign_causality(small).algebraic_loops)
    assert n_loop and not bg.derive_state_space(small).aux
    assert SHARED_MIN_UNKNOWNS >= 44   # the 2 x 2 grid's loop: 44 unknowns


def test_expand_aux_symbols_and_printing():
    model = bg.loads(rc_grid(2, seed=3))
    ss = bg.derive_state_space(model, shared=True)
    names = {str(w) for w, _ in ss.aux}
    assert names and all(n.startswith("_w") for n in names)
    assert set(ss.symbols) == set(model.parameters) & set(ss.symbols)
    assert not names & set(ss.symbols)
    text = str(ss)
    assert "where (" in text and next(iter(names)) in text
    full = ss.expand_aux()
    assert not full.aux
    for M in (full.A, full.B, full.C, full.D):
        assert not {str(s) for s in M.free_symbols} & names
    _close(full.to_numpy(), ss.to_numpy())


def test_missing_value_names_the_auxiliary():
    model = bg.loads(rc_grid(2, seed=3))
    ss = bg.derive_state_space(model, shared=True)
    ss.parameters = {k: v for k, v in ss.parameters.items() if k != "Rl_h_0_0"}
    with pytest.raises(bg.errors.ParameterError, match="Rl_h_0_0"):
        ss.to_numpy()


def test_balanced_bridge_zero_entry_falls_back_exactly():
    # A Wheatstone bridge with equal arms: the bridge capacitor is not driven by U
    # (B[q_Cb] = 0 exactly). The shared form cannot prove a zero: the nested solve decides.
    text = """format: hybond/1
name: bridge
parameters:
  R: {value: 2.0}
  Cb: {value: 0.5}
  Rb: {value: 3.0}
elements:
  U: {type: Se, value: 1}
  top: {type: "0"}
  a: {type: "0"}
  b: {type: "0"}
  r1: {type: "1"}
  r2: {type: "1"}
  r3: {type: "1"}
  r4: {type: "1"}
  br: {type: "1"}
  R1: {type: R, value: R}
  R2: {type: R, value: R}
  R3: {type: R, value: R}
  R4: {type: R, value: R}
  RB: {type: R, value: Rb}
  CB: {type: C, value: Cb}
bonds: [U -> top, top -> r1, r1 -> R1, r1 -> a, top -> r2, r2 -> R2, r2 -> b,
        a -> r3, r3 -> R3, b -> r4, r4 -> R4, a -> br, br -> b, br -> RB, br -> CB]
"""
    model = bg.loads(text)
    shared = bg.derive_state_space(model, shared=True)
    nested = bg.derive_state_space(model, shared=False)
    assert sympy.cancel(shared.expand_aux().B[0, 0]) == 0 == nested.B[0, 0]
    _close(shared.to_numpy(), nested.to_numpy())


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tree=trees, flips=st.data())
def test_random_networks_shared_equals_nested(tree, flips):
    # every loop (and the derivative-causality solve) in shared form
    model = _Builder(flips).build(tree)
    for states in ("energy", "coenergy"):
        shared = bg.derive_state_space(model, states=states, shared=True)
        nested = bg.derive_state_space(model, states=states, shared=False)
        assert shared.states == nested.states
        _close(shared.to_numpy(), nested.to_numpy())
    np.testing.assert_allclose(frequency_response(shared, S_POINTS),
                               [1 / (2 + impedance(tree, s)) for s in S_POINTS],
                               rtol=1e-8, atol=1e-12)


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tree=trees)
def test_random_networks_transfer_functions_identical(tree):
    # exact: both transfer functions come out of the same canonical field computation
    model = _Builder(None).build(tree)
    s = sympy.Symbol("s")
    shared = bg.derive_state_space(model, states="coenergy", shared=True)
    nested = bg.derive_state_space(model, states="coenergy", shared=False)
    assert shared.transfer_function(s) == nested.transfer_function(s)
