"""Each fault kind changes exactly the affected signal, in exactly its time window."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import bondgraph as bg
from bondgraph import SimulationError
from bondgraph.faults import (ActuatorBias, ActuatorGain, SensorBias, SensorDrift,
                              SensorDropout, SensorGain, SensorStuck, SwitchStuck)

PAPER = Path(__file__).resolve().parents[1] / "models" / "dc_motor_pump_tank.yaml"
DT = 1e-3


@pytest.fixture(scope="module")
def paper():
    return bg.load(PAPER)


@pytest.fixture(scope="module")
def clean(paper):
    return bg.simulate(paper, 10.0, DT)


def _only_column_changed(tr, clean, j, window):
    """Measured column j differs from the truth only inside window; the rest is untouched."""
    np.testing.assert_array_equal(tr.x, clean.x)
    np.testing.assert_array_equal(tr.y, clean.y)
    assert tr.events == clean.events
    others = [c for c in range(tr.y.shape[1]) if c != j]
    np.testing.assert_array_equal(tr.y_measured[:, others], clean.y[:, others])
    np.testing.assert_array_equal(tr.y_measured[~window, j], clean.y[~window, j])


def test_sensor_bias_on_current_from_4s(paper, clean):
    tr = bg.simulate(paper, 10.0, DT, faults=[SensorBias("i", start=4.0, offset=0.5)])
    w = clean.t >= 4.0
    _only_column_changed(tr, clean, 0, w)
    np.testing.assert_allclose(tr.y_measured[w, 0], clean.y[w, 0] + 0.5, rtol=0, atol=1e-12)


def test_sensor_drift_with_end(paper, clean):
    f = SensorDrift("omega", start=2.0, end=6.0, rate=3.0)
    tr = bg.simulate(paper, 10.0, DT, faults=[f])
    w = (clean.t >= 2.0) & (clean.t < 6.0)
    _only_column_changed(tr, clean, 1, w)
    np.testing.assert_allclose(tr.y_measured[w, 1] - clean.y[w, 1], 3.0 * (clean.t[w] - 2.0),
                               atol=1e-10)


def test_sensor_gain(paper, clean):
    tr = bg.simulate(paper, 10.0, DT, faults=[SensorGain("l", start=5.0, factor=0.9)])
    w = clean.t >= 5.0
    _only_column_changed(tr, clean, 2, w)
    np.testing.assert_allclose(tr.y_measured[w, 2], 0.9 * clean.y[w, 2], rtol=1e-14)


def test_sensor_stuck_at_onset_value_and_at_given_value(paper, clean):
    tr = bg.simulate(paper, 10.0, DT, faults=[SensorStuck("l", start=3.0, end=7.0)])
    w = (clean.t >= 3.0) & (clean.t < 7.0)
    _only_column_changed(tr, clean, 2, w)
    onset = clean.y[np.argmax(w), 2]
    assert np.all(tr.y_measured[w, 2] == onset)
    tr2 = bg.simulate(paper, 10.0, DT, faults=[SensorStuck("l", start=3.0, value=1.0)])
    w2 = clean.t >= 3.0
    _only_column_changed(tr2, clean, 2, w2)
    assert np.all(tr2.y_measured[w2, 2] == 1.0)


def test_sensor_dropout_nan_and_zero(paper, clean):
    tr = bg.simulate(paper, 10.0, DT, faults=[SensorDropout("omega", start=1.0, end=1.5)])
    w = (clean.t >= 1.0) & (clean.t < 1.5)
    _only_column_changed(tr, clean, 1, w)
    assert np.all(np.isnan(tr.y_measured[w, 1]))
    tr0 = bg.simulate(paper, 10.0, DT, faults=[SensorDropout("omega", start=1.0, end=1.5,
                                                             fill="zero")])
    _only_column_changed(tr0, clean, 1, w)
    assert np.all(tr0.y_measured[w, 1] == 0.0)


def test_sensor_faults_compose_in_order(paper, clean):
    faults = [SensorGain("i", start=1.0, factor=2.0), SensorBias("i", start=2.0, offset=1.0)]
    tr = bg.simulate(paper, 10.0, DT, faults=faults)
    w = clean.t >= 2.0
    np.testing.assert_allclose(tr.y_measured[w, 0], 2.0 * clean.y[w, 0] + 1.0, rtol=1e-14)


def _paper_A(mode):
    import sys
    sys.path.insert(0, str(Path(__file__).parent))
    from test_simulate import paper_matrices
    return paper_matrices(mode)


def test_actuator_bias_is_exact_at_an_off_grid_onset(paper, clean):
    t0, t1 = 2.0004, 2.5
    tr = bg.simulate(paper, 10.0, DT, faults=[ActuatorBias("U", start=t0, end=t1, offset=-24.0)])
    before = tr.t < t0
    # the clean run may take the compiled kernel (bondgraph.compiled): equal to rounding
    np.testing.assert_allclose(tr.x[before], clean.x[before], rtol=1e-12, atol=1e-12)
    w = (tr.t >= t0) & (tr.t < t1)
    assert np.all(tr.u[w, 0] == 24.0) and np.all(tr.u[~w, 0] == 48.0)
    assert np.all(tr.u_nominal == 48.0)
    # the same input, piecewise, by solve_ivp from the sample before the onset
    k = int(np.floor(t0 / DT))
    assert set(tr.mode[k:k + 400]) == {"closed"}
    A, B = _paper_A("closed")
    seg1 = solve_ivp(lambda t, x: A @ x + B[:, 0] * 48.0, (tr.t[k], t0), tr.x[k], rtol=1e-12,
                     atol=1e-12, method="DOP853")
    seg2 = solve_ivp(lambda t, x: A @ x + B[:, 0] * 24.0, (t0, tr.t[k + 300]), seg1.y[:, -1],
                     rtol=1e-12, atol=1e-12, method="DOP853", t_eval=tr.t[k + 1:k + 301])
    np.testing.assert_allclose(tr.x[k + 1:k + 301], seg2.y.T, rtol=1e-8, atol=1e-10)
    # less voltage: the motor current drops inside the window, measured = true (no sensor fault)
    assert tr.column("i")[np.argmax(tr.t >= 2.4)] < clean.column("i")[np.argmax(tr.t >= 2.4)] - 1
    np.testing.assert_array_equal(tr.y_measured, tr.y)


def test_actuator_gain(paper, clean):
    tr = bg.simulate(paper, 10.0, DT, faults=[ActuatorGain("U", start=1.0, factor=0.5)])
    w = tr.t >= 1.0
    assert np.all(tr.u[w, 0] == 24.0) and np.all(tr.u[~w, 0] == 48.0)
    # the clean run may take the compiled kernel (bondgraph.compiled): equal to rounding
    np.testing.assert_allclose(tr.x[tr.t < 1.0], clean.x[clean.t < 1.0], rtol=1e-12, atol=1e-12)
    # half the voltage: closed-mode equilibrium level k (U/2)/Ra / r = 0.77 < 1.5, never switches
    assert tr.events == [] and tr.column("l").max() < 1.5
    assert abs(tr.column("l")[-1] - 0.002 * 24 / 4 / (1.59e-6 * 1e3 * 9.8)) < 0.01


def test_valve_stuck_closed_overrides_the_automaton(paper, clean):
    tr = bg.simulate(paper, 10.0, DT, faults=[SwitchStuck("valve", start=0.0, state="off")])
    # the automaton still commands "open" at the first crossing of 1.5 ...
    assert tr.events[0][1:] == ("closed", "open")
    assert abs(tr.events[0][0] - clean.events[0][0]) < 1e-12
    assert len(tr.events) == 1
    # ... but the flow stays in the closed dynamics: the level settles near 1.54
    assert set(tr.flow_mode) == {"closed"}
    assert tr.mode[-1] == "open"
    assert tr.column("l")[-1] > 1.5
    assert "flow_mode" in tr.to_dataframe().columns


def test_valve_stuck_open_window_only(paper, clean):
    tr = bg.simulate(paper, 10.0, DT, faults=[SwitchStuck("valve", start=1.0, end=2.0, state="on")])
    w = (tr.t >= 1.0) & (tr.t < 2.0)
    assert set(tr.flow_mode[w]) == {"open"} and set(tr.mode[w]) == {"closed"}
    # the clean run may take the compiled kernel (bondgraph.compiled): equal to rounding
    np.testing.assert_allclose(tr.x[tr.t < 1.0], clean.x[clean.t < 1.0], rtol=1e-12, atol=1e-12)
    assert tr.column("l")[np.argmax(tr.t >= 2.0)] < clean.column("l")[np.argmax(clean.t >= 2.0)]
    assert np.all(tr.flow_mode[tr.t >= 2.0] == tr.mode[tr.t >= 2.0])


def test_stuck_switch_builds_an_undeclared_mode_on_the_fly(paper):
    text = PAPER.read_text()
    head, _, _ = text.partition("modes:")
    only_closed = head + "modes:\n  closed: {off: [valve]}\n"
    model = bg.loads(only_closed)
    assert list(model.modes) == ["closed"]
    tr = bg.simulate(model, 10.0, DT, faults=[SwitchStuck("valve", start=0.0, state="on")])
    assert set(tr.flow_mode) == {"closed[valve=on]"}
    assert list(model.modes) == ["closed"]  # the user's model is untouched
    ref = bg.simulate(paper, 10.0, DT, mode0="open", faults=[])
    ref_still = bg.simulate(bg.loads(PAPER.read_text().partition("automaton:")[0]), 10.0, DT,
                            mode0="open")
    np.testing.assert_allclose(tr.x, ref_still.x, rtol=1e-10, atol=1e-12)
    assert ref.x.shape == tr.x.shape


def test_noise_is_seeded_and_only_where_asked(paper, clean):
    a = bg.simulate(paper, 10.0, DT, noise={"l": 0.01}, seed=7)
    b = bg.simulate(paper, 10.0, DT, noise={"l": 0.01}, seed=7)
    c = bg.simulate(paper, 10.0, DT, noise={"l": 0.01}, seed=8)
    np.testing.assert_array_equal(a.y_measured, b.y_measured)
    assert not np.array_equal(a.y_measured, c.y_measured)
    np.testing.assert_array_equal(a.y, clean.y)
    np.testing.assert_array_equal(a.y_measured[:, :2], clean.y[:, :2])
    e = a.y_measured[:, 2] - clean.y[:, 2]
    assert abs(e.std() - 0.01) < 0.0005 and abs(e.mean()) < 0.0005


def test_stuck_sensor_reads_a_constant_even_with_noise(paper):
    tr = bg.simulate(paper, 5.0, DT, noise={"i": 0.1}, seed=1,
                     faults=[SensorStuck("i", start=2.0)])
    w = tr.t >= 2.0
    assert np.ptp(tr.y_measured[w, 0]) == 0.0 and np.ptp(tr.y_measured[~w, 0]) > 0.1


@pytest.mark.parametrize("fault, message", [
    (SensorBias("h", start=1.0, offset=1.0), "unknown output 'h'"),
    (ActuatorBias("V", start=1.0, offset=1.0), "unknown input 'V'"),
    (SwitchStuck("j_hyd", start=1.0), "not a switched junction"),
])
def test_fault_targets_are_checked(paper, fault, message):
    with pytest.raises(SimulationError, match=message):
        bg.simulate(paper, 1.0, DT, faults=[fault])


def test_fault_windows_are_checked():
    with pytest.raises(ValueError, match="after start"):
        SensorBias("i", start=2.0, end=1.0)
    with pytest.raises(ValueError, match="on.*off"):
        SwitchStuck("valve", state="ajar")
    with pytest.raises(ValueError, match="fill"):
        SensorDropout("i", fill="hold")
    assert "bias on i" in SensorBias("i", start=4.0, offset=0.5).describe()
