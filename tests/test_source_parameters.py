"""Parameter overrides reach source values (issue 9, bug 5a).

A source ``U: {type: Se, value: Ua}`` must follow ``parameters: {Ua: 24}`` in
a scenario and ``simulate(parameters=...)``; before the fix the derived
state space held the file's float (48 V) and the override was silently lost.
"""
from __future__ import annotations

import textwrap

import numpy as np
import pytest

import bondgraph
from bondgraph.scenario import load_scenario


def test_input_vector_follows_overrides(paper_model_path):
    ss = bondgraph.derive_state_space(bondgraph.load(paper_model_path), "closed",
                                      states="coenergy")
    assert ss.u0.tolist() == [48.0]
    assert ss.input_vector({"Ua": 24}).tolist() == [24.0]
    assert ss.input_values == {"U": 48.0}          # display value, unchanged


def test_simulate_paper_with_lower_supply(paper_model_path):
    # Steady state of the closed mode is linear in the supply: half the
    # voltage, half the current and speed (the tank level keeps rising).
    model = bondgraph.load(paper_model_path)
    full = bondgraph.simulate(model, t_end=0.5, dt=1e-3)
    half = bondgraph.simulate(model, t_end=0.5, dt=1e-3, parameters={"Ua": 24})
    assert np.all(half.u[:, 0] == 24.0) and np.all(full.u[:, 0] == 48.0)
    np.testing.assert_allclose(half.y[-1, :2], full.y[-1, :2] / 2, rtol=1e-9)


def test_simulate_dc_motor_steady_speed(models_dir):
    # CTMS DC motor: omega_ss = K V / (b Ra + K^2), with V0 overridden.
    model = bondgraph.load(models_dir / "dc_motor_inertia.yaml")
    tr = bondgraph.simulate(model, t_end=20.0, dt=1e-2, parameters={"V0": 5.0})
    K, b, Ra = 0.01, 0.1, 1.0
    assert tr.u[0].tolist() == [5.0, 0.0]
    assert tr.y[-1, 1] == pytest.approx(K * 5.0 / (b * Ra + K ** 2), rel=1e-6)


def test_derived_source_value_follows_its_base_parameter():
    model = bondgraph.loads(textwrap.dedent("""\
        format: hybond/1
        name: rc
        parameters: {Ub: 3, gain: 2, U0: gain*Ub, R: 1, C: 1}
        elements:
          U: {type: Se, value: U0}
          j: {type: "1"}
          R: {type: R, value: R}
          C: {type: C, value: C}
          i: {type: Df}
        bonds: [U -> j, j -> R, j -> C, j -> i]
        """))
    ss = bondgraph.derive_state_space(model)
    assert ss.u0.tolist() == [6.0]
    assert ss.input_vector({"Ub": 5}).tolist() == [10.0]
    assert ss.input_vector({"U0": 1}).tolist() == [1.0]


def test_scenario_parameters_reach_the_source(tmp_path, models_dir):
    sc = tmp_path / "half.yaml"
    sc.write_text(textwrap.dedent(f"""\
        format: hybond-scenario/1
        model: {models_dir / 'series_rlc.yaml'}
        t_end: 0.5
        dt: 1.0e-3
        parameters: {{U0: 3}}
        """))
    tr = load_scenario(sc).run()
    assert np.all(tr.u[:, 0] == 3.0)
    # the capacitor charges to the source voltage: e_C1 -> 3 V, not 12 V
    assert tr.x[-1, 1] == pytest.approx(3.0, rel=1e-4)
