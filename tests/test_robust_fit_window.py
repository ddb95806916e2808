"""The robust method's fit window and parameter-fault sizes (campaign draws, 4 plants).

Each case is one stored draw of the 1000-run campaigns (``models/campaigns/
<system>_robust.yaml``, run number in the comment): the plant's parameters within
+-5 %, the campaign's noise seed, one fault; rebuilt by ``_robust_runs.campaign_run``
and diagnosed as ``hybond campaign`` does. All fail on session 8's code.

- A sensor fault that misleads the mode tracking (a w1 gain that hides the
  clutch's engagement from the automaton's guards; an h1 drift next to a valve
  switch) leaves the isolation fitting mode a's hypotheses past the point where
  the plant left mode a: the longest window then named the hypothesis that
  absorbs the other mode's dynamics (w2, h2). The window now stops growing where
  no single fault in mode a explains it any more.
- A large parameter change read through its first-order sensitivity: a load
  resistance R that enters the equations as 1/R and goes up 167 % read as +63 %
  (d / (1 + d)), an armature resistance up 442 % as +313 %. The size is now the
  model's own (the mode's matrices at the candidate value).
"""
from __future__ import annotations

import pytest

from _robust_runs import campaign_run
from bondgraph.faults import SensorDrift, SensorGain

DRIVETRAIN_87 = {"J1": 0.0019130983726490338, "J2": 0.0005013899516857213,
                 "K": 0.0517548552979409, "La": 0.0019737174541197763,
                 "Ra": 0.5105004822455089, "V0": 23.706514299407427,
                 "b1": 0.00010173300723352196, "b2": 0.002059921189351013}
TANKS_440 = {"A1": 0.007851794299738316, "A2": 0.007541184628880148,
             "Qp": 5.889483949902661e-05, "R1": 10246.7549932346, "R13": 1477.6189671384418,
             "R2": 1534.6259683332955}
BUCK_257 = {"C": 4.743563083812319e-05, "L": 0.0009950827048391443, "R": 5.014235426368778,
            "RL": 0.05046304825017305, "Rd": 0.049560144457446456, "Rs": 0.03137646898098312,
            "Vin": 11.935636265905895}
STARTER_325 = {"J": 0.019894755653448604, "K": 0.09863596601453675,
               "La": 0.005113739784369629, "R1": 0.7923459415292311,
               "R2": 0.39055331884610517, "Ra": 0.20457226163235764,
               "Rs": 0.049751055029961556, "U0": 23.95808742566676, "b": 0.020426905574216427}

# (system, parameters, noise seed, fault, input profile, label)
MISLED = [
    # run 87: w1 reads 0.49 x from 1.0 s (the tracker opens the clutch there; the plant
    # stays engaged until 1.32 s and engages again at 2.40 s); session 8 named w2
    ("drivetrain_clutch", DRIVETRAIN_87, 8469643968358482448,
     SensorGain("w1", 0.99786, factor=0.487198), 0, "sensor:w1"),
    # run 440: h1 drifts +10.4 mm/s from 85.9 s; session 8 named h2
    ("two_tanks_valve", TANKS_440, 6740032125168241425,
     SensorDrift("h1", 85.87927509618163, rate=0.010426350165638247), 1, "sensor:h1"),
]


@pytest.mark.parametrize("system, par, seed, fault, profile, label", MISLED)
def test_fit_window_ends_where_the_mode_stops_holding(system, par, seed, fault, profile,
                                                       label):
    phys, r = campaign_run(system, parameters=par, noise_seed=seed, faults=[fault],
                           onset=fault.start, input=profile)
    assert not r.alarms[r.t < fault.start].any()
    assert r.diagnosed == label, r.candidates[-1]
    assert r.estimates[0]["candidate"] == label


# (system, parameters, noise seed, (parameter, plant value), onset, true relative size)
LARGE = [
    ("buck_converter", BUCK_257, 5927428233872647965, ("R", 13.361528599184872),
     0.0038639809257041, 1.6723057198369744),          # run 257: session 8 read 0.63
    ("dc_motor_starter", STARTER_325, 6549764054092512741, ("Ra", 1.0842847198863055),
     1.3155809669315275, 4.421423599431527),           # run 325: session 8 read 3.13
]


@pytest.mark.parametrize("system, par, seed, component, onset, size", LARGE)
def test_large_parameter_fault_sized_by_the_model(system, par, seed, component, onset, size):
    phys, r = campaign_run(system, parameters=par, noise_seed=seed, component=component,
                           onset=onset)
    label = f"component:{component[0]}"
    assert r.diagnosed == label
    e = r.estimates[0]
    assert e["candidate"] == label and e["kind"] == "parameter"
    assert e["size"] == pytest.approx(size, rel=0.1)
    # the first-order reading is kept beside it, and is the one that is off
    assert abs(e["linear_size"] - size) > 0.2 * size
    assert 0 < e["std"] < 0.1 * size
