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

from pathlib import Path

import numpy as np
import pytest

import bondgraph
from bondgraph.faults import SensorBias
from bondgraph.scenario import load_scenario
from diagnosis.campaign.execute import diagnosed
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


# (scenario, guarded output, onset, bias, seed): the faulty reading crosses the guard
# out of the mode the plant is in (two tanks: h1 + 0.3 m above "h1 >= 0.40" while
# the valve is closed; buck: iL + 0.3 A, its hysteresis band 0.75-1.25 A), which
# session 6's code blamed on the tank's area (A1) and on the inductance (L)
CASES = [("two_tanks_noise", "h1", 30.0, 0.3, 3), ("buck_noise", "iL", 3.0e-3, 0.3, 4)]


@pytest.mark.parametrize("scenario, output, onset, size, seed", CASES)
def test_bias_on_a_guarded_sensor_isolated_with_its_onset(scenario, output, onset, size, seed):
    sc, D = _setup(scenario)
    m = sc.model
    rng = np.random.default_rng(seed)
    par = {k: p.value * (1 + rng.uniform(-0.05, 0.05)) for k, p in m.parameters.items()
           if not p.derived}
    tr = bondgraph.simulate(m, sc.t_end, sc.dt, x0=sc.x0, faults=[SensorBias(output, onset,
                            offset=size)], noise=sc.noise, seed=seed, parameters=par,
                            mode0=sc.mode0)
    r = D.run(tr.t, tr.u_nominal, tr.y_measured, x0=sc.x0, mode0=sc.mode0)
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
