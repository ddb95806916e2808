"""After a sensor is isolated, the guards on the other outputs read the predictions of
the filters that do not read it (``robust_accommodate.retrack_without``).

The mode tracking without a faulty sensor scores the modes by filters that do not read
it, and guards that read the sensor read its estimate from the other outputs. Guards
that read a healthy output read that output's one-step prediction: before, the full
filter's, which reads the faulty sensor too. Where two outputs share a state the full
filter's prediction of the healthy one is pulled towards the faulty reading: the
drivetrain's load-shaft speed w2 stuck at ~330 rad/s while the clutch is engaged (w1 =
w2) held the motor-speed prediction above the 250 rad/s opening threshold for 0.3 s
after w1 itself had crossed it, at every opening of the clutch after the fault (main:
mode right 0.848 on campaign run 11); the two tanks' h2 read with a gain of -18.6
pulled the h1 prediction of the open valve's filter (0.940 on run 194). The filter that
does not read the sensor lags where the faulty reading still carried what it lost: the
buck's output voltage stuck near its mean leaves the current's prediction from the
current alone short of the hysteresis thresholds the current turns at, so the full
filter's prediction stands unless its errors on the output exceed the other's by the
tracker's switch margin (run 303: 0.956 on main, 0.811 with the reduced filter's
prediction always read). The reduced filter's prediction is less sure where the faulty
sensor carried most of what is known of the output's state: a guard on it holds only
where it holds with the output moved by the excess of its bound over the full
filter's (the paper's level without the motor speed, 0.22 m against 0.03 m: read as a
point it crossed the 1.5 m threshold the level stopped 1 cm short of, run 834 0.984 on
main, 0.576), which is ~0 where the other outputs observe that state as well (the
tanks' h1; with the whole bound to clear, run 194 closed the valve late: 0.977).

Each case is one stored draw of the 1000-run campaigns
(``models/campaigns/<system>_robust.yaml``, run number in the comment), rebuilt by
``_robust_runs.campaign_run``.
"""
from __future__ import annotations

import pytest

from _robust_runs import campaign_run, mode_right_from
from bondgraph.faults import SensorDrift, SensorGain, SensorStuck
from diagnosis.campaign.execute import diagnosed

DRIVETRAIN_11 = {"J1": 0.0019379060065283782, "J2": 0.0005003529013043985,
                 "K": 0.05124412034617182, "La": 0.002082439392759012,
                 "Ra": 0.4774495533764493, "V0": 23.90363178854423,
                 "b1": 9.553710370124593e-05, "b2": 0.0019271518028842547}
TANKS_194 = {"A1": 0.007666664208471471, "A2": 0.007945460373061796,
             "Qp": 5.743588642034552e-05, "R1": 9705.776950168882,
             "R13": 1499.652101109387, "R2": 1488.565559633481}

BUCK_303 = {"C": 4.747777602187536e-05, "L": 0.001041857036249852, "R": 5.057922984362241,
            "RL": 0.04961151721661425, "Rd": 0.04935774200226706,
            "Rs": 0.031096749294465872, "Vin": 11.812051207644162}

PAPER_834 = {"Cy": 1.5964292456017985e-06, "J": 4.2654801331902244e-05,
             "La": 0.053516784855850666, "R": 10145.853682778505, "Ra": 4.052185732347623,
             "S": 0.9623921454073864, "Ua": 45.806514731646224, "f": 0.0002576425949638423,
             "g": 9.535024090228461, "k": 0.0020619080332055515, "rho": 1019.5305528494046}

CASES = [
    # run 11: w2 frozen at 1.024 s with the clutch engaged (main: 0.848 mode right)
    ("drivetrain_clutch", DRIVETRAIN_11, 1596327804961057724,
     SensorStuck("w2", start=1.02393453844159), 0, "switch:clutch", "sensor:w2"),
    # run 194: h2 read with a factor -18.6 from 19.5 s (main: 0.940)
    ("two_tanks_valve", TANKS_194, 1682988050933218658,
     SensorGain("h2", start=19.5221777355847, factor=-18.6117184452262), 0, "switch:valve",
     "sensor:h2"),
    # run 303: v frozen at 2.09 ms (main: 0.956; the reduced filter's prediction always
    # read: 0.811)
    ("buck_converter", BUCK_303, 1697224161411436874,
     SensorStuck("v", start=0.00209058601475404), 1, "switch", "sensor:v"),
    # run 834: omega drifting at -108.7 rad/s^2 from 2.56 s (main: 0.984; the level
    # prediction of the filter without omega, bound ~0.22 m, read as a point: 0.576)
    ("paper", PAPER_834, 5563347315517730887,
     SensorDrift("omega", start=2.56034415193542, rate=-108.714006599347), 1, "switch:valve",
     "sensor:omega"),
]


@pytest.mark.parametrize("system, par, seed, fault, profile, switch, label", CASES)
def test_guards_on_healthy_outputs_read_the_sensor_free_prediction(system, par, seed, fault,
                                                                   profile, switch, label):
    phys, r = campaign_run(system, parameters=par, noise_seed=seed, faults=[fault],
                           onset=fault.start, input=profile)
    named = [n for _, n in diagnosed(r, switch).named]
    assert named == [label]
    # every switch of the plant after the fault found within a few samples of it: the
    # guards on the healthy outputs fire where those outputs cross their thresholds
    # (the buck's from its onset 0.929, as on main: what is left is the tracking
    # from the current alone; 0.811 over the record with the reduced filter's
    # prediction always read), and a guard on a prediction less sure than the full
    # filter's holds only beyond the excess of its bound (the paper's 0.978 from the
    # onset, as on main: 160 samples of a late switch at 3.99 s; 0.576 with the
    # level read as a point; the two tanks' 0.977 with the h1 prediction's whole
    # bound to clear, 0.992 with its excess over the full filter's, ~0)
    after, whole = {"buck_converter": (0.92, 0.95), "paper": (0.97, 0.98)}.get(system,
                                                                               (0.99, 0.99))
    assert mode_right_from(r, phys, fault.start) >= after
    assert mode_right_from(r, phys, 0.0) >= whole
