"""State carried across a switch that puts a storage element in derivative causality.

Two capacitors, each with a leak, joined by a switched 1-junction without
resistance: joined, one capacitor is in derivative causality (``e1 = e2``).
Closing the switch conserves the charge ``q1 + q2`` and equalises the efforts.
"""
from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings, strategies as st

import bondgraph as bg
from bondgraph.reinit import storage_constraints

TEXT = """
format: hybond/1
name: two_caps
parameters: {{C1: {C1}, C2: {C2}, R1: {R1}, R2: {R2}}}
elements:
  j1: {{type: "0"}}
  C1: {{type: C, value: C1}}
  R1: {{type: R, value: R1}}
  sw: {{type: "1", switch: true}}
  j2: {{type: "0"}}
  C2: {{type: C, value: C2}}
  R2: {{type: R, value: R2}}
  e1: {{type: De}}
  e2: {{type: De}}
bonds:
  - j1 -> C1
  - j1 -> R1
  - j1 -> sw
  - sw -> j2
  - j2 -> C2
  - j2 -> R2
  - j1 -> e1
  - j2 -> e2
modes:
  apart: {{off: [sw]}}
  joined: {{}}
automaton:
  initial: apart
  transitions:
    - {{from: apart, to: joined, when: "e1 <= {th}"}}
"""


def model(C1=2.0, C2=3.0, R1=1.0, R2=5.0, th=3.0):
    return bg.loads(TEXT.format(C1=C1, C2=C2, R1=R1, R2=R2, th=th))


def check(C1, C2, R1, R2, e10, e20, th, states="coenergy", dt=0.01):
    m = model(C1, C2, R1, R2, th)
    x0 = [e10, e20] if states == "coenergy" else [C1 * e10, C2 * e20]
    t_end = 3 * R1 * C1 * math.log(e10 / th) + 20 * dt
    tr = bg.simulate(m, t_end, dt, x0=x0, states=states)
    # apart: e1 = e10 exp(-t / R1 C1) reaches th at t_s
    t_s = R1 * C1 * math.log(e10 / th)
    assert len(tr.events) == 1 and tr.events[0][1:] == ("apart", "joined")
    assert abs(tr.events[0][0] - t_s) < 1e-9 * max(1.0, t_s)
    # joined: charge conservation at t_s, then one RC decay with R1 || R2 on C1 + C2
    e2s = e20 * math.exp(-t_s / (R2 * C2))
    e_join = (C1 * th + C2 * e2s) / (C1 + C2)
    tau = (C1 + C2) / (1 / R1 + 1 / R2)
    after = tr.t > t_s
    want = e_join * np.exp(-(tr.t[after] - t_s) / tau)
    got = tr.x[after] if states == "coenergy" else tr.x[after] / [C1, C2]
    # both columns: the state and the capacitor in derivative causality (its constrained value)
    np.testing.assert_allclose(got[:, 0], want, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(got[:, 1], want, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(tr.y[after, 1], want, rtol=1e-9, atol=1e-12)
    return tr


def test_joining_two_capacitors_conserves_charge():
    tr = check(2.0, 3.0, 1.0, 5.0, 5.0, 1.0, 3.0)
    assert tr.state_names == ["e_C1", "e_C2"]


def test_same_rule_with_energy_states():
    tr = check(2.0, 3.0, 1.0, 5.0, 5.0, 1.0, 3.0, states="energy")
    assert tr.state_names == ["q_C1", "q_C2"]


@settings(max_examples=15, deadline=None)
@given(C1=st.floats(0.1, 10), C2=st.floats(0.1, 10), R1=st.floats(0.1, 10), R2=st.floats(0.1, 10),
       e10=st.floats(2.0, 10.0), e20=st.floats(-5.0, 5.0))
def test_charge_conservation_property(C1, C2, R1, R2, e10, e20):
    check(C1, C2, R1, R2, e10, e20, th=1.0, dt=0.05 * R1 * C1)


def test_constraints_of_the_junction_structure():
    m = model()
    vals = m.parameter_values()
    K, L = storage_constraints(m, frozenset({"sw"}), vals, m.inputs)
    assert K.shape[0] == 0  # apart: both capacitors are free
    K, L = storage_constraints(m, frozenset(), vals, m.inputs)
    assert K.shape == (1, 2)
    # q1/C1 = q2/C2
    k = K[0] / K[0, 0]
    np.testing.assert_allclose(k, [1.0, -2.0 / 3.0], rtol=1e-12)


def test_paper_modes_have_no_storage_constraint():
    m = bg.load("models/dc_motor_pump_tank.yaml")
    for mode in m.modes.values():
        K, _ = storage_constraints(m, frozenset(mode.off), m.parameter_values(), m.inputs)
        assert K.shape[0] == 0


def test_stuck_switch_joining_capacitors_carries_the_charge_at_the_break():
    # No automaton switch: a stuck-on fault at t = 0.5 joins the capacitors.
    from bondgraph.faults import SwitchStuck
    m = model(th=-1.0)  # the guard never holds
    tr = bg.simulate(m, 2.0, 0.01, x0=[5.0, 1.0], faults=[SwitchStuck("sw", start=0.5, state="on")])
    assert tr.events == []
    e1 = 5.0 * math.exp(-0.5 / 2.0)
    e2 = 1.0 * math.exp(-0.5 / 15.0)
    e_join = (2.0 * e1 + 3.0 * e2) / 5.0
    k = int(round(0.5 / 0.01))
    assert tr.flow_mode[k - 1] == "apart" and tr.flow_mode[k] == "joined"
    np.testing.assert_allclose(tr.x[k], [e_join, e_join], rtol=1e-12)
    # charge before = charge after (at the same instant)
    np.testing.assert_allclose(2.0 * e1 + 3.0 * e2, 5.0 * tr.x[k, 0], rtol=1e-12)


VALVE_INERTIA = """
format: hybond/1
name: pipe_with_valve
parameters: {P: 10, L: 2, R: 1}
elements:
  src: {type: Se, value: P}
  j0: {type: "0"}
  sw: {type: "1", switch: true}
  L: {type: I, value: L}
  R: {type: R, value: R}
  q: {type: Df}
bonds:
  - src -> j0
  - j0 -> sw
  - sw -> L
  - sw -> R
  - sw -> q
modes:
  open: {}
  shut: {off: [sw]}
automaton:
  initial: open
  transitions:
    - {from: open, to: shut, when: "q >= 5"}
"""


def test_closing_valve_stops_the_inertia_and_a_mode_without_states_runs():
    # open: L q' = P - R q, q = 10 (1 - exp(-t/2)) reaches 5 at t = 2 ln 2; shut: the off
    # junction imposes zero flow, the inertia is in derivative causality and loses its momentum.
    tr = bg.simulate(bg.loads(VALVE_INERTIA), 5.0, 0.01)
    assert len(tr.events) == 1 and abs(tr.events[0][0] - 2 * math.log(2)) < 1e-9
    before = tr.t < tr.events[0][0]
    np.testing.assert_allclose(tr.x[before, 0], 10 * (1 - np.exp(-tr.t[before] / 2)), rtol=1e-10,
                               atol=1e-12)
    assert np.all(tr.x[~before, 0] == 0.0) and np.all(tr.y[~before, 0] == 0.0)
    assert set(tr.mode[~before]) == {"shut"}


def test_separating_capacitors_keeps_each_charge():
    # joined on [0, 0.5) by a stuck switch, then apart: at 0.5 each capacitor keeps
    # the common effort (the dependent one's charge comes from the joined constraint)
    from bondgraph.faults import SwitchStuck
    m = model(th=-1.0)
    tr = bg.simulate(m, 1.0, 0.01, x0=[5.0, 1.0],
                     faults=[SwitchStuck("sw", start=0.0, end=0.5, state="on")])
    e0 = (2.0 * 5.0 + 3.0 * 1.0) / 5.0
    tau = 5.0 / (1 + 1 / 5.0)
    np.testing.assert_allclose(tr.x[0], [e0, e0], rtol=1e-12)
    e_half = e0 * math.exp(-0.5 / tau)
    k = 50
    np.testing.assert_allclose(tr.x[k], [e_half, e_half], rtol=1e-10)
    t = tr.t[k:] - 0.5
    np.testing.assert_allclose(tr.x[k:, 0], e_half * np.exp(-t / 2.0), rtol=1e-10)
    np.testing.assert_allclose(tr.x[k:, 1], e_half * np.exp(-t / 15.0), rtol=1e-10)
