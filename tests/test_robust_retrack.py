"""The robust method's mode tracking after a sensor is isolated (diagnosis.robust_accommodate).

When the sensor a guard reads is faulty, the modes are tracked again without it and the
guards read its estimate from the other outputs. Each case is one stored draw of the
1000-run campaigns (``models/campaigns/<system>_robust.yaml``, run number in the
comment), rebuilt by ``_robust_runs.campaign_run``: the plant within +-5 % of nominal,
the campaign's noise seed, one sensor fault.

* The paper's level estimated from the pump's current and speed has a bound (~0.7 m)
  as wide as the valve's band (0.8-1.5 m): its point value crosses the thresholds on
  its own noise. A guard on it holds only over its whole bound, so the valve of a tank
  whose level stays below the threshold is not opened (session 9's code: mode right
  0.23).
* The two tanks' h2 follows the valve's modes both ways (each mode's cost is the lower
  one by more than the switch margin somewhere): the residuals find the switches, and
  a guard on h1's estimate holds only over its bound; the estimate is the reduced
  filters' handed over along the tracked sequence (each mode's filter runs free over
  the record, its estimate is that of a plant that never left the mode: the guards
  ping-ponged). Session 9's code: mode right 0.72-0.88.
* The buck's voltage does not follow the transistor within a cost window; its current
  estimated from the voltage (bound ~0.18 A) resolves the 0.5 A hysteresis band: the
  guards read the point estimate as before (a guard held over the bound never fires
  on a current that turns at the threshold: mode right 0.58 with the bound rule).

The paper and tanks cases fail on session 9's code; the buck case fails with the
bound read everywhere (session 9's unlanded branch ``mode11``).
"""
from __future__ import annotations

import pytest

from _robust_runs import campaign_run, mode_right_from
from bondgraph.faults import SensorDrift, SensorStuck

PAPER_18 = {"Ua": 47.21187065292551, "Ra": 3.9357915146586726, "La": 0.054525743769407664,
            "J": 4.333712764917463e-05, "f": 0.0002722533385313606, "k": 0.0019289541922182009,
            "g": 9.67703006189089, "S": 0.9669034093603228, "Cy": 1.6690475868547848e-06,
            "R": 9677.823429934211, "rho": 1027.6662294672615}
TANKS_5 = {"A1": 0.007866522154864566, "A2": 0.007942568069075114, "R1": 10382.622880181483,
           "R13": 1497.49654018895, "R2": 1552.5109686330707, "Qp": 5.8492651242450736e-05}
TANKS_7 = {"A1": 0.007575589217815167, "A2": 0.007504178139895429, "R1": 9846.937702120827,
           "R13": 1553.9155658869709, "R2": 1559.260524910733, "Qp": 5.9715079760279924e-05}
BUCK_471 = {"Vin": 12.03391971704718, "L": 0.0009679934265242509, "RL": 0.05192470521332774,
            "C": 4.6855589299843025e-05, "R": 4.999282389216706, "Rs": 0.030559144966686453,
            "Rd": 0.04851824667970613}

# (system, parameters, noise seed, fault, input profile, label, least mode right)
CASES = [
    # run 18: the level frozen at 2.35 s below the valve's threshold
    ("paper", PAPER_18, 336466711170529569, SensorStuck("l", 2.3450641699961965), 1,
     "sensor:l", 0.99),
    # run 5: h1 frozen at 90.3 s while the valve keeps cycling
    ("two_tanks_valve", TANKS_5, 3865947338678112564, SensorStuck("h1", 90.25610769558227), 0,
     "sensor:h1", 0.9),
    # run 7: h1 drifts -22.9 mm/s from 24.2 s
    ("two_tanks_valve", TANKS_7, 3834820284417522946,
     SensorDrift("h1", 24.223958946286842, rate=-0.022932460821398288), 0, "sensor:h1", 0.95),
    # run 471: iL frozen at 1.2 ms; the converter keeps switching every ~85 us
    ("buck_converter", BUCK_471, 6858122106265160858, SensorStuck("iL", 0.0012037519869818824),
     1, "sensor:iL", 0.95),
]


@pytest.mark.parametrize("system, par, seed, fault, profile, label, least", CASES)
def test_modes_tracked_without_the_faulty_sensor(system, par, seed, fault, profile, label,
                                                  least):
    phys, r = campaign_run(system, parameters=par, noise_seed=seed, faults=[fault],
                           onset=fault.start, input=profile)
    assert r.diagnosed == label
    assert mode_right_from(r, phys, fault.start) >= least
