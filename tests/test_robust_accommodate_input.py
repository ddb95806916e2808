"""Actuator fault accommodation of the robust method (diagnosis.robust_accommodate.retrack_input).

Every mode's filter is given the commanded input, so an actuator fault misleads them
all alike: after it, no mode may explain the outputs (the starter's supply read directly
by two voltage sensors: "no mode" for the rest of the record) or the tracker follows the
mode whose error best absorbs the fault (the buck's transistor, the two tanks' valve).
Once an actuator is isolated with a size, the modes are tracked again on the input the
plant received by the estimate, the size fitted again over the whole record along the
accommodated modes until every output is explained.

Each case is one stored draw of the 1000-run campaigns (``models/campaigns/<system>_robust.yaml``,
run number in the comment), rebuilt by ``_robust_runs.campaign_run``. On main before the
accommodation (f7adcbb) their mode right after the onset was 0.00-0.74 and the starter's
supply bias was sized 17.5 % off (the first fit's window is one mode's).
"""
from __future__ import annotations

import numpy as np
import pytest

from _robust_runs import campaign_run, mode_right_from
from bondgraph.faults import ActuatorBias, ActuatorGain
from diagnosis.robust_accommodate import corrected_input

STARTER_295 = {"J": 0.01987531078445281, "K": 0.09588650456451314, "La": 0.005010261603476298,
               "R1": 0.8362611930793119, "R2": 0.3863098339438645, "Ra": 0.19292349627469985,
               "Rs": 0.04909548024272083, "U0": 25.15570646265849, "b": 0.01912302128507847}
BUCK_141 = {"C": 4.8944384880113136e-05, "L": 0.0009711864417595628, "R": 5.216013069445565,
            "RL": 0.052095862962855725, "Rd": 0.048568391590143783, "Rs": 0.02891632291023632,
            "Vin": 12.240627600975786}
TANKS_31 = {"A1": 0.0079963731721213, "A2": 0.007605871708723048, "Qp": 6.162984463763848e-05,
            "R1": 9821.371189210437, "R13": 1510.24728623924, "R2": 1428.9726953270776}

# (system, parameters, noise seed, fault, input profile, label, true size)
CASES = [
    # run 295: the supply 11.5 V low from 1.76 s ("no mode" from there on main)
    ("dc_motor_starter", STARTER_295, 9021923968896706751,
     ActuatorBias("U", 1.7558483640015925, offset=-11.543218227336304), 1, "actuator:U",
     -11.543218227336304),
    # run 141: the supply 42 V low from 2.29 ms (the transistor's modes swapped on main)
    ("buck_converter", BUCK_141, 7794276396107064192,
     ActuatorBias("Vs", 0.0022885912889509426, offset=-41.94988352795433), 1, "actuator:Vs",
     -41.94988352795433),
    # run 31: the pump's gain -0.22 from 26.9 s (the valve's modes wrong on main)
    ("two_tanks_valve", TANKS_31, 1454360356885640211,
     ActuatorGain("Q1", 26.948353695263464, factor=-0.21777009536464842), 0, "actuator:Q1",
     -1.2177700953646484),
]


@pytest.mark.parametrize("system, par, seed, fault, profile, label, size", CASES)
def test_modes_tracked_on_the_input_the_plant_received(system, par, seed, fault, profile, label,
                                                       size):
    phys, r = campaign_run(system, parameters=par, noise_seed=seed, faults=[fault],
                           onset=fault.start, input=profile)
    assert r.diagnosed == label
    assert mode_right_from(r, phys, fault.start) >= 0.99
    # no mode is reported missing after the fault (the filters explain the record)
    assert not [d for d in r.discrete_faults if d.kind == "no-mode"]
    e = r.estimates[0]
    assert e["candidate"] == label
    if "window_size" in e:
        # refitted over the record: at least as close to the truth as the first fit
        assert abs(e["size"] - size) <= abs(e["window_size"] - size)
    if system == "dc_motor_starter":
        assert abs(e["size"] - size) <= 0.1 * abs(size)


def test_corrected_input():
    t = np.arange(6) * 0.5
    u = np.column_stack([np.full(6, 2.0), np.arange(6.0)])
    b = corrected_input(t, u, 1, {"onset": 1.0, "kind": "bias", "size": -0.5})
    np.testing.assert_array_equal(b[:, 0], u[:, 0])
    np.testing.assert_array_equal(b[:, 1], [0, 1, 1.5, 2.5, 3.5, 4.5])
    g = corrected_input(t, u, 0, {"onset": 1.2, "kind": "gain", "size": 0.25})
    np.testing.assert_array_equal(g[:, 0], [2, 2, 2, 2.5, 2.5, 2.5])
    assert u[3, 0] == 2.0 and u[2, 1] == 2.0         # the commanded input is not changed
