"""A guard switch that a sensor fault's jump caused and the residuals undid at once
(diagnosis.robust._undone).

Each case is one stored draw of the 1000-run campaigns
(``models/campaigns/<system>_robust.yaml``, run number in the comment), rebuilt by
``_robust_runs.campaign_run``: the plant within +-5 % of nominal, the campaign's noise
seed, one fault.

* A level sensor's bias or gain steps the reading across the valve's guard (the
  paper's 1.5 m, the two tanks' h1 threshold): the guard switches on the reading and
  the residuals undo it within a window. The plant never switched, so the detection
  is not paused there. Session 11's code paused it from 3 windows before that switch
  to the filters' settling after it; the filters absorbed the step meanwhile and the
  paper's runs were named ``switch:valve`` (a missed switch), the tanks' named the
  valve beside the sensor, its modes wrong after the fault.
* A valve that really opens for a moment and then sticks closed gives the same pair
  of switches, but the closed filter's innovations grow after the crossing rather than
  jump at it; a converter's transistor that turns on at its current threshold and sticks
  off a few samples later makes the off filter's innovations jump, but from a current
  at its threshold, not clearly short of it. Those pairs stay, and so does the
  detection's pause (no alarm before the switch stuck, the switch named).
"""
from __future__ import annotations

import numpy as np
import pytest

from _robust_runs import campaign_run
from bondgraph.faults import SensorBias, SensorGain, SwitchStuck
from diagnosis.campaign.execute import diagnosed
from diagnosis.robust_options import RobustOptions

PAPER_941 = {"Ua": 49.63003545042978, "Ra": 3.8557982269473654, "La": 0.05307207538191241,
             "J": 4.466985414758216e-05, "f": 0.000250673347083364, "k": 0.001969328317533332,
             "g": 10.098676433532034, "S": 0.9941503892603983, "Cy": 1.5785409134139453e-06,
             "R": 9318.902347163534, "rho": 1049.9581164952829}
PAPER_102 = {"Ua": 47.39959934048624, "Ra": 4.140467278474805, "La": 0.054196394213434584,
             "J": 4.124509578297908e-05, "f": 0.00027102917337719064, "k": 0.0019608744939329766,
             "g": 10.083275987838102, "S": 0.980361943164887, "Cy": 1.5697479814413921e-06,
             "R": 9564.314719041604, "rho": 1011.7617281381714}
TANKS_242 = {"A1": 0.007686468967294955, "A2": 0.008132721813352367, "R1": 9908.746793988017,
             "R13": 1524.2820915164505, "R2": 1510.5396289460941, "Qp": 6.075213761413814e-05}
BUCK_52 = {"Vin": 11.700920037401037, "L": 0.0009859162966672727, "RL": 0.052181732600849476,
           "C": 4.8779210763165995e-05, "R": 4.832333645156845, "Rs": 0.029044509796725654,
           "Rd": 0.04752404494403203}
TANKS_318 = {"A1": 0.0076068057125015884, "A2": 0.007591502184702375, "R1": 9776.319715369435,
             "R13": 1528.605161590207, "R2": 1568.0200778037918, "Qp": 5.931261049620103e-05}

# (system, parameters, noise seed, fault, input profile, label, least mode right)
SENSOR = [
    # run 941: a +0.43 m level bias at 4.39 s
    ("paper", PAPER_941, 9177818829892739277, SensorBias("l", 4.390716618518229,
                                                         offset=0.4272776749303255),
     0, "sensor:l", 0.99),
    # run 102: the level read 1.34 times from 2.97 s
    ("paper", PAPER_102, 8666657194285661193, SensorGain("l", 2.9696757875781703,
                                                         factor=1.3407965629223033),
     0, "sensor:l", 0.99),
    # run 242: a +1.46 m h1 bias at 29.4 s
    ("two_tanks_valve", TANKS_242, 920360291192299184,
     SensorBias("h1", 29.378906084430668, offset=1.4579309665850781), 0, "sensor:h1", 0.99),
]


@pytest.mark.parametrize("system, par, seed, fault, profile, label, least", SENSOR)
def test_sensor_jump_across_a_guard_is_no_switch(system, par, seed, fault, profile, label,
                                                  least):
    phys, r = campaign_run(system, parameters=par, noise_seed=seed, faults=[fault],
                           onset=fault.start, input=profile)
    # detected at the step, by the 3-sample rule (no pause around a switch that did
    # not happen)
    k = int(np.searchsorted(r.t, fault.start))
    alarms = np.asarray(r.alarms).any(axis=1)
    assert alarms.any() and not alarms[:k].any()
    assert int(np.argmax(alarms)) - k <= RobustOptions().persistence
    # the sensor is named, and no switch beside it
    named = [n for _, n in diagnosed(r, label).named]
    assert named and named[0] == label
    assert not any(n.startswith("switch:") for n in named)
    est = np.array([str(m) for m in r.mode_estimate], dtype=object)
    truth = np.array([str(m) for m in phys], dtype=object)
    assert float(np.mean(est == truth)) >= least


SWITCH = [
    # two tanks run 318: the valve opens at 18.1 s (its guard), sticks closed at 18.52 s:
    # the closed filter's innovations grow after the crossing
    ("two_tanks_valve", TANKS_318, 5697017774205284378,
     SwitchStuck("valve", 18.5233861355359, state="off"), 0, "switch:valve"),
    # buck run 52: the transistor turns on as its current falls to 0.75 A and sticks off
    # 5 us later; the off filter's innovations jump and decay as for a sensor's step,
    # but the current reached its threshold (the prediction within its bound of it)
    ("buck_converter", BUCK_52, 7382987297255613058,
     SwitchStuck("sw", 0.0022047766351778585, state="off"), 0, "switch:sw"),
]


@pytest.mark.parametrize("system, par, seed, fault, profile, label", SWITCH)
def test_real_short_switch_keeps_its_pause(system, par, seed, fault, profile, label):
    phys, r = campaign_run(system, parameters=par, noise_seed=seed, faults=[fault],
                           onset=fault.start, input=profile)
    k = int(np.searchsorted(r.t, fault.start))
    assert not np.asarray(r.alarms)[:k].any()
    named = [n for _, n in diagnosed(r, label).named]
    assert named and named[0] == label
