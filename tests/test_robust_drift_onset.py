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

import numpy as np
import pytest

from _robust_runs import faulty_run
from bondgraph.faults import SensorDrift


# (scenario, output, onset, rate, seed): detected 0.6 s (paper, level -1 m/s) and
# 4.7 s (starter, current -3 A/s) after the onset
CASES = [("paper_noise", "l", 4.7, -1.0, 1), ("paper_noise", "l", 4.7, -1.0, 4),
         ("starter_noise", "i", 4.0, -3.0, 3)]


@pytest.mark.parametrize("scenario, output, onset, rate, seed", CASES)
def test_slow_drift_isolated_with_its_rate(scenario, output, onset, rate, seed):
    sc, tr, r = faulty_run(scenario, SensorDrift(output, onset, rate=rate), seed)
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
