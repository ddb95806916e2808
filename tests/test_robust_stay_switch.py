"""A real switch the residuals found, then left without its guard
(diagnosis.robust_modes: ``drop_blips``, ``_stay_into``, ``track``'s hold).

Each case is one stored draw of the 1000-run campaigns
(``models/campaigns/<system>_robust.yaml``, run number in the comment), rebuilt by
``_robust_runs.campaign_run``: the plant within +-5 % of nominal, the campaign's noise
seed, one fault.

* The two tanks' level h1 creeps up to the valve's 0.40 m guard; the plant opens the
  valve, but the guard only grazes its threshold on the closed filter's noisy
  prediction, so the residuals find the opening. Then either the valve sticks
  closed a second later, or an h2 sensor fault starts while it is open: the
  residuals switch back, with no guard near. Before, the pair was dropped as a
  fault's blip (both switches within the settling plus a window), or the hold of
  the fault's re-tracking started two windows before the switch back and covered
  the opening: either way the estimate stayed closed through a real opening and the
  closed filter alarmed before the fault (the tanks' 15 early alarms of session 12,
  all named ``sensor:h2`` first). Now the opening stays; the switch back is judged as
  a stuck valve or a fault (``switch_or_fault``), and a fault's hold starts after the
  opening.
* A stay is told from a chatter: the starter's current drift makes the residuals
  flip between its modes near their guards. A switch into the mode that ends a
  short stay (shorter than the check window) is part of the flipping, and the hold
  still covers it (the starter's modes stay right). So is a switch into the mode
  made while a fault was already under way (an alarm of the source mode's filter
  in the window before it).
"""
from __future__ import annotations

import numpy as np
import pytest

from _robust_runs import campaign_run, mode_right_from
from bondgraph.faults import SensorBias, SensorDrift, SwitchStuck
from diagnosis.campaign.execute import diagnosed
from diagnosis.campaign.metrics import first_indication

TANKS_535 = {"A1": 0.007491676464573257, "A2": 0.007518063741636986, "R1": 9840.999272007239,
             "R13": 1455.5923997954103, "R2": 1460.8655271921016, "Qp": 5.7691460730895906e-05}
TANKS_488 = {"A1": 0.008085200783710474, "A2": 0.007854873614813173, "R1": 10061.354478413947,
             "R13": 1473.2386937647561, "R2": 1518.1969255429494, "Qp": 6.150631045776349e-05}
TANKS_291 = {"A1": 0.007900760864793223, "A2": 0.007682043399004217, "R1": 9627.78961238141,
             "R13": 1521.4199488290756, "R2": 1456.0364632068727, "Qp": 5.947020885279018e-05}
STARTER_270 = {"U0": 22.926275908548444, "Rs": 0.05066604195755967, "R1": 0.8060507295648552,
               "R2": 0.3967495932685655, "Ra": 0.19257501928580947, "La": 0.004925498782753101,
               "K": 0.10306333668009851, "J": 0.020026666203878378, "b": 0.01993135786955549}
TANKS_58 = {"A1": 0.007792297040464435, "A2": 0.007641217007746314, "R1": 10157.303598208166,
            "R13": 1480.1637903784588, "R2": 1498.3877850445551, "Qp": 6.236352231339979e-05}

# (system, parameters, noise seed, fault, input profile, label)
CASES = [
    # run 535: the valve opens at 19.3 s (h1 at its guard), sticks closed at 19.99 s
    ("two_tanks_valve", TANKS_535, 3398124354646031712,
     SwitchStuck("valve", 19.98779360388765, state="off"), 0, "switch:valve"),
    # run 488: the third opening, at 55.2 s, sticks closed at 56.05 s (the slower pump)
    ("two_tanks_valve", TANKS_488, 8507327085480029261,
     SwitchStuck("valve", 56.04737348608329, state="off"), 1, "switch:valve"),
    # run 291: the valve opens at 18.9 s; h2 reads +0.56 m from 19.86 s
    ("two_tanks_valve", TANKS_291, 3821279600986314558,
     SensorBias("h2", 19.860502717429192, offset=0.5557309054449533), 1, "sensor:h2"),
    # run 58: the valve opens at 81.5 s; h2 reads +0.64 m from 81.82 s
    ("two_tanks_valve", TANKS_58, 615676572842114512,
     SensorBias("h2", 81.82385310896954, offset=0.6446491741364565), 0, "sensor:h2"),
]


@pytest.mark.parametrize("system, par, seed, fault, profile, label", CASES)
def test_real_opening_before_the_fault_is_kept(system, par, seed, fault, profile, label):
    phys, r = campaign_run(system, parameters=par, noise_seed=seed, faults=[fault],
                           onset=fault.start, input=profile)
    verdict = diagnosed(r, label)
    # detected (an alarm or a named candidate), and not before the fault: the
    # opening was followed
    t_d = first_indication(r.t, np.asarray(r.alarms), verdict.named)
    assert t_d is not None and t_d >= fault.start
    named = [n for _, n in sorted(verdict.named, key=lambda p: p[0])]
    assert named and named[0] == label
    assert mode_right_from(r, phys, 0.0) >= 0.99


def test_chatter_is_no_stay():
    """Starter run 270: the current sensor drifts at -18.6 A/s from 4.62 s and the
    residuals flip between the starter's modes near their guards; exempting each
    flip into a mode from the fault's hold (the guard near, but the stay before it
    short) let one through and cost 6 % of the modes (0.999 -> 0.941)."""
    fault = SensorDrift("i", 4.620720430764374, rate=-18.61680681777406)
    phys, r = campaign_run("dc_motor_starter", parameters=STARTER_270,
                           noise_seed=5719839886977576012, faults=[fault], onset=fault.start)
    assert mode_right_from(r, phys, 0.0) >= 0.99
    named = [n for _, n in sorted(diagnosed(r, "sensor:i").named, key=lambda p: p[0])]
    assert named and named[0] == "sensor:i"
