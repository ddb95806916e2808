"""Reproduction of the paper's section 5.4 on the real pipeline
(model file -> derive -> simulate -> observer bank)."""
import numpy as np
import pytest

import bondgraph
from bondgraph.faults import SensorBias, SwitchStuck

from diagnosis import ObserverBank

from _diag_paper import POLES, TABLE4

MODEL = "models/dc_motor_pump_tank.yaml"
BIAS = 0.5      # A, ~4 % of the 12 A steady current, 17 T11 (the paper gives no size)


@pytest.fixture(scope="module")
def model():
    import os
    return bondgraph.load(os.path.join(os.path.dirname(__file__), "..", MODEL))


@pytest.fixture(scope="module")
def bank(model):
    models = {m: bondgraph.derive_state_space(model, m, states="coenergy") for m in model.modes}
    return ObserverBank(models, POLES, model.automaton)


@pytest.fixture(scope="module")
def fault_free(model):
    return bondgraph.simulate(model, 10.0, 1e-3)


@pytest.fixture(scope="module")
def biased(model):
    return bondgraph.simulate(model, 10.0, 1e-3, faults=[SensorBias("i", start=4.0, offset=BIAS)])


def test_bank_uses_the_derived_models(bank):
    assert bank.state_names == ["f_La", "f_J", "e_tank"]
    assert bank.output_names == ["i", "omega", "l"]
    np.testing.assert_allclose(bank.gain("closed", 0), [131.23, -370162.5, 25947.8], rtol=2e-4)
    np.testing.assert_allclose(bank.gain("open", 0), [130.23, -364581.3, 24848.9], rtol=2e-4)


def test_fault_free_default_no_alarm_and_modes(bank, fault_free):
    tr = fault_free
    res = bank.run(tr.t, tr.u, tr.y_measured, TABLE4)
    assert res.isolated == [] and not res.alarms.any()
    assert res.discrete_faults == []
    assert res.mode_accuracy(tr.mode) >= 0.99
    assert len(res.switches) == len(tr.events) == 4
    for sw, ev in zip(res.switches, tr.events):
        assert (sw.source, sw.target) == (ev[1], ev[2])
        assert abs(sw.onset - ev[0]) <= 2e-3            # rewind finds the switching instant
        assert 0 <= sw.time - ev[0] <= 0.025            # declared within 25 ms


def test_paper_method_reproduces_its_weakness(bank, fault_free):
    tr = fault_free
    res = bank.run(tr.t, tr.u, tr.y_measured, TABLE4, method="paper")
    acc = res.mode_accuracy(tr.mode)
    # wrong for a few tens of ms after every switch and at start-up (1.37 %)
    assert 0.97 < acc < 0.99
    wrong = np.flatnonzero([a != b for a, b in zip(res.mode_estimate, tr.mode)])
    after_switch = [k for k in wrong
                    if min([tr.t[k] - e[0] for e in tr.events if tr.t[k] >= e[0]] + [9.0]) < 0.05
                    or tr.t[k] < 0.1]
    assert len(after_switch) == len(wrong)
    # the wrong-mode observers cross their thresholds: the literal rule raises
    # alarms although nothing is faulty
    assert res.alarms.any()
    assert res.isolated == []                     # ...but never the Table 2 pattern


def test_bias_on_current_sensor(bank, biased):
    tr = biased
    res = bank.run(tr.t, tr.u, tr.y_measured, TABLE4)
    k4 = int(np.searchsorted(tr.t, 4.0 - 1e-9))
    # r11 and r21 leave their thresholds at once, nothing else does there
    assert abs(res.residuals[k4, 0, 0]) > 0.03 and abs(res.residuals[k4, 1, 0]) > 0.03
    assert abs(res.residuals[k4 - 1, 0, 0]) < 0.03 and abs(res.residuals[k4 - 1, 1, 0]) < 0.03
    assert not res.signatures[k4 - 1].any()
    np.testing.assert_array_equal(res.signatures[k4], [[True, False, False]] * 2)
    assert res.isolated_outputs == ["i"]
    assert 4.0 <= res.isolated[0][0] <= 4.0 + 3e-3          # persistence of 3 samples
    assert res.mode_accuracy(tr.mode) >= 0.99
    after = tr.t >= 4.0
    est = np.array(res.mode_estimate, dtype=object)
    assert np.mean(est[after] == tr.mode[after]) >= 0.99
    paper = bank.run(tr.t, tr.u, tr.y_measured, TABLE4, method="paper")
    assert paper.isolated == [(pytest.approx(4.0), "i")]


def test_noise_default_beats_paper(bank, model):
    tr = bondgraph.simulate(model, 6.0, 1e-3, noise={"i": 0.003, "omega": 0.01, "l": 0.003},
                            seed=5)
    res = bank.run(tr.t, tr.u, tr.y_measured, TABLE4)
    paper = bank.run(tr.t, tr.u, tr.y_measured, TABLE4, method="paper")
    assert res.isolated == [] and res.discrete_faults == []
    # the noisy level can satisfy 'l >= 1.5' tens of ms before the switch: the
    # switch may be taken early on the automaton's word, then undone
    assert res.mode_accuracy(tr.mode) >= 0.98
    assert paper.mode_accuracy(tr.mode) < 0.9
    for ev in tr.events:
        assert any(abs(s.onset - ev[0]) < 0.01 and s.target == ev[2] for s in res.switches)


def test_valve_stuck_closed_is_a_discrete_fault(bank, model):
    tr = bondgraph.simulate(model, 10.0, 1e-3, faults=[SwitchStuck("valve", start=4.0, state="off")])
    res = bank.run(tr.t, tr.u, tr.y_measured, TABLE4)
    kinds = {f.kind for f in res.discrete_faults}
    assert kinds, "a stuck valve must be reported"
    # the residuals follow the physics (valve closed) even where the automaton says open
    k = int(np.searchsorted(tr.t, 6.0))
    assert res.mode_estimate[k] == "closed"
    assert res.isolated == []
