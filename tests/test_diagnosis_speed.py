"""The fast default method gives the numbers of the straightforward one.

The optimised offline path (switch test by superposition, tests that cannot
accept a switch skipped, segment states reused) and the streaming path are
checked against the reference path (every triggered test run, each by
rerunning the observers) on records with many switches.
"""
import os

import numpy as np
import pytest

import bondgraph
from bondgraph.faults import SensorBias
from diagnosis import ObserverBank
from diagnosis.offline import run_rewind

from _diag_paper import POLES, TABLE4

MODEL = os.path.join(os.path.dirname(__file__), "..", "models", "dc_motor_pump_tank.yaml")


@pytest.fixture(scope="module")
def paper():
    model = bondgraph.load(MODEL)
    models = {m: bondgraph.derive_state_space(model, m, states="coenergy") for m in model.modes}
    return model, ObserverBank(models, POLES, model.automaton)


def _reference(bank, t, u, y, T):
    # the straightforward path: RewindCore(..., reference=True)
    return run_rewind(bank, *bank.prepare(t, u, y), bank._thresholds(T), reference=True)


def _same(a, b, atol=1e-8):
    np.testing.assert_allclose(a.residuals, b.residuals, rtol=1e-8, atol=atol)
    np.testing.assert_array_equal(a.alarms, b.alarms)
    assert a.mode_estimate == b.mode_estimate
    assert a.isolated == b.isolated
    assert [(s.source, s.target) for s in a.switches] == [(s.source, s.target) for s in b.switches]
    np.testing.assert_allclose([(s.time, s.onset) for s in a.switches],
                               [(s.time, s.onset) for s in b.switches], atol=1e-12)
    assert [(f.time, f.kind) for f in a.discrete_faults] == \
        [(f.time, f.kind) for f in b.discrete_faults]


@pytest.mark.parametrize("noise", [None, {"i": 0.003, "omega": 0.01, "l": 0.003}],
                         ids=["noise-free", "noisy"])
def test_fast_default_equals_reference_over_many_switches(paper, noise):
    model, bank = paper
    tr = bondgraph.simulate(model, 25.0, 1e-3, noise=noise, seed=7,
                            faults=[SensorBias("omega", start=21.0, offset=0.5)])
    assert len(tr.events) >= 12
    fast = bank.run(tr.t, tr.u, tr.y_measured, TABLE4)
    ref = _reference(bank, tr.t, tr.u, tr.y_measured, TABLE4)
    _same(fast, ref)
    assert len(fast.switches) >= len(tr.events)
    assert fast.isolated_outputs == ["omega"]
    assert fast.mode_accuracy(tr.mode) > 0.98


def test_fast_default_equals_reference_without_automaton(paper):
    # no automaton: the first mode is decided from the residuals and every
    # switch comes from the residuals alone (no guard prior, no guard tests)
    model, bank0 = paper
    bank = ObserverBank(dict(zip(bank0.mode_names, bank0.models)), POLES)
    tr = bondgraph.simulate(model, 12.0, 1e-3)
    fast = bank.run(tr.t, tr.u, tr.y_measured, TABLE4)
    ref = _reference(bank, tr.t, tr.u, tr.y_measured, TABLE4)
    _same(fast, ref)
    assert len(fast.switches) >= len(tr.events)


def test_stream_equals_offline_over_many_switches(paper):
    model, bank = paper
    tr = bondgraph.simulate(model, 20.0, 1e-3, noise={"i": 0.003, "omega": 0.01, "l": 0.003},
                            seed=11, faults=[SensorBias("l", start=17.0, offset=0.2)])
    assert len(tr.events) >= 10
    off = bank.run(tr.t, tr.u, tr.y_measured, TABLE4)
    s = bank.stream(1e-3, TABLE4)
    for k in range(len(tr.t)):
        s.step(tr.u[k], tr.y_measured[k])
    on = s.result()
    _same(on, off, atol=1e-8)
    assert off.isolated_outputs == ["l"]
