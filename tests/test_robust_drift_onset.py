"""The robust method on a slow sensor drift (two plants).

A drift's excess reaches the detector's bound only once the ramp has grown to it:
the CUSUM's last zero is late by the time that takes (hundreds of samples for a slow
drift), and a ramp fitted from there (the filter has already absorbed what came
before) loses to whatever parameter step mimics the rest (session 7's code named
the paper's pump friction ``f`` or inertia ``J`` for its level sensor's drift, the
starter's inertia for its current sensor's). The isolation searches the drift's
onset back along the mode segment; the fit from that onset names the drift and
estimates its rate.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import bondgraph
from bondgraph.faults import SensorDrift
from bondgraph.scenario import load_scenario
from diagnosis.robust import RobustDiagnoser

MODELS = Path(__file__).resolve().parent.parent / "models"
_CACHE: dict = {}


def _setup(scenario):
    if scenario not in _CACHE:
        sc = load_scenario(MODELS / "scenarios" / f"{scenario}.yaml")
        m = sc.model
        ss = {md: bondgraph.derive_state_space(m, md, states="coenergy") for md in m.modes}
        _CACHE[scenario] = (sc, RobustDiagnoser(ss, m.automaton, noise=sc.noise, tolerance=0.05))
    return _CACHE[scenario]


# (scenario, output, onset, rate, seed): detected 0.6 s (paper, level -1 m/s) and
# 4.7 s (starter, current -3 A/s) after the onset
CASES = [("paper_noise", "l", 4.7, -1.0, 1), ("paper_noise", "l", 4.7, -1.0, 4),
         ("starter_noise", "i", 4.0, -3.0, 3)]


@pytest.mark.parametrize("scenario, output, onset, rate, seed", CASES)
def test_slow_drift_isolated_with_its_rate(scenario, output, onset, rate, seed):
    sc, D = _setup(scenario)
    m = sc.model
    rng = np.random.default_rng(seed)
    par = {k: p.value * (1 + rng.uniform(-0.05, 0.05)) for k, p in m.parameters.items()
           if not p.derived}
    tr = bondgraph.simulate(m, sc.t_end, sc.dt, x0=sc.x0, faults=[SensorDrift(output, onset,
                            rate=rate)], noise=sc.noise, seed=seed, parameters=par,
                            mode0=sc.mode0)
    r = D.run(tr.t, tr.u_nominal, tr.y_measured, x0=sc.x0, mode0=sc.mode0)
    assert not r.alarms[tr.t < onset].any()
    first = tr.t[np.argmax(r.alarms.any(axis=1))]
    assert first > onset + 0.5            # detected late: the case this is about
    label = f"sensor:{output}"
    assert r.diagnosed == label, r.candidates[-1]
    e = r.estimates[0]
    assert e["candidate"] == label and e["kind"] == "drift"
    assert e["size"] == pytest.approx(rate, rel=0.05)
    # the onset far closer than the detection (a slow ramp's first samples are
    # within the noise, so not to the sample)
    assert abs(e["onset"] - onset) < 0.25 * (first - onset)
    assert r.mode_accuracy(tr.mode) >= 0.99
