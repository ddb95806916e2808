"""The robust method on a fault of the sensor its guards read (two plants).

A level (or current) sensor's bias that makes its guard hold on the reading
misleads the mode tracker before anything is detected: the tracker switches (the
plant does not), the detection pauses around that switch, and the detector's onset
falls after the pause, on a filter that has absorbed the bias. The isolation then
searches the onset back (with the plant in the mode before the switch the fault
caused), and after the sensor is isolated the modes are tracked again on its
corrected reading (fault accommodation) and the fault fitted again on them.
"""
from __future__ import annotations

import pytest

from _robust_runs import faulty_run
from bondgraph.faults import SensorBias
from diagnosis.campaign.execute import diagnosed


# (scenario, guarded output, onset, bias, seed): the faulty reading crosses the guard
# out of the mode the plant is in (two tanks: h1 + 0.3 m above "h1 >= 0.40" while
# the valve is closed; buck: iL + 0.3 A, its hysteresis band 0.75-1.25 A), which
# session 6's code blamed on the tank's area (A1) and on the inductance (L)
CASES = [("two_tanks_noise", "h1", 30.0, 0.3, 3), ("buck_noise", "iL", 3.0e-3, 0.3, 4)]


@pytest.mark.parametrize("scenario, output, onset, size, seed", CASES)
def test_bias_on_a_guarded_sensor_isolated_with_its_onset(scenario, output, onset, size, seed):
    sc, tr, r = faulty_run(scenario, SensorBias(output, onset, offset=size), seed)
    assert not r.alarms[tr.t < onset].any()
    label = f"sensor:{output}"
    assert r.diagnosed == label, r.candidates[-1]
    # named first: no discrete fault blamed before it (the switch the fault caused)
    assert diagnosed(r, "switch").named[0][1] == label
    e = r.estimates[0]
    assert e["candidate"] == label and e["kind"] == "bias"
    assert abs(e["onset"] - onset) <= 2.5 * sc.dt
    assert e["size"] == pytest.approx(size, rel=0.1)
    # the modes tracked on the corrected reading
    assert r.mode_accuracy(tr.mode) >= 0.95
