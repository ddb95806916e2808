"""A parameter fault accommodated: after a component is isolated with its size, the
modes are tracked on the model with the parameter changed
(``robust_component.retrack_parameter``).

Every mode's filter is on the nominal model, so a parameter fault misleads them all
alike and the tracker follows whichever mode's error absorbs it: the two tanks' outlet
R2 at 47 or 332 times nominal keeps the second tank full with the valve closed, which
only the nominal *open* filter expects (the tracker stayed open from the next closing
on: main's mode right 0.570 and 0.520); the buck's winding resistance RL at 161 times
nominal moves the inductor current's slopes, and the tracker's switch times drift off
the plant's (0.658). Each case is one stored draw of the 1000-run campaigns
(``models/campaigns/<system>_robust.yaml``, run number in the comment), rebuilt by
``_robust_runs.campaign_run``; on each the component is named first and sized (the
record fit's size, within 1 % of the truth, is the one the modes are tracked at).
"""
from __future__ import annotations

import pytest

from _robust_runs import campaign_run, mode_right_from

TANKS_78 = {"A1": 0.007688947629308684, "A2": 0.007514132820001196,
            "Qp": 5.990799558056508e-05, "R1": 9617.500167142816,
            "R13": 1556.9494274590008, "R2": 1430.1273968177982}
TANKS_739 = {"A1": 0.007488191812382806, "A2": 0.008106081145151203,
             "Qp": 5.892602124127229e-05, "R1": 9652.311181034884,
             "R13": 1492.7825441897298, "R2": 1459.9510637470469}
BUCK_854 = {"C": 4.563862007144585e-05, "L": 0.0009988393374706418, "R": 4.798803643426852,
            "RL": 0.04860800221350354, "Rd": 0.05037751672529798,
            "Rs": 0.031053255280759175, "Vin": 11.514783551854569}

CASES = [
    # system, plant, noise seed, (parameter, value after the onset), onset, profile, size
    # run 78: R2 x 47 at 27.1 s (main: mode right 0.570)
    ("two_tanks_valve", TANKS_78, 7097927017120846246, ("R2", 70987.1914490869),
     27.0800964112468, 1, 46.3247942993913),
    # run 739: R2 x 332 at 29.2 s (main: 0.520)
    ("two_tanks_valve", TANKS_739, 6466034142898681041, ("R2", 498812.392692875),
     29.1896882446174, 1, 331.541595128583),
    # run 854: RL x 161 at 3.06 ms (main: 0.658)
    ("buck_converter", BUCK_854, 7819792029897928216, ("RL", 8.07486082337931),
     0.00306029155288335, 0, 160.497216467586),
]


@pytest.mark.parametrize("system, par, seed, comp, onset, profile, size", CASES)
def test_modes_tracked_on_the_changed_model(system, par, seed, comp, onset, profile, size):
    phys, r = campaign_run(system, parameters=par, noise_seed=seed, component=comp,
                           onset=onset, input=profile)
    label = f"component:{comp[0]}"
    assert r.diagnosed == label
    e = r.estimates[0]
    assert e["candidate"] == label and e["kind"] == "parameter"
    assert abs(e["size"] - size) <= 0.1 * size
    assert mode_right_from(r, phys, onset) >= 0.98
    assert mode_right_from(r, phys, 0.0) >= 0.99
    # no switch disagreement after the onset: the changed model's modes explain it
    assert not [d for d in r.discrete_faults if d.time >= onset]
