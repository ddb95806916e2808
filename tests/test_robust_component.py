"""A component fault behind a switch disagreement (diagnosis.robust_component).

Stored draws of the buck converter's 1000-run campaign
(``models/campaigns/buck_converter_robust.yaml``), rebuilt by
``_robust_runs.campaign_run``: the inductor's winding resistance RL steps to several
hundred times nominal, which holds the current under the transistor's turn-off
threshold: the transistor stays on. The nominal "on" filter expects a rising current
and loses to the "off" one; the first pass reports a missed switch ("transistor stuck
off?") and follows "off" to the end. On main (476c32d) their mode right was 0.21 and
0.65, and nothing continuous was isolated (``switch:sw`` named). The parameter
hypothesis on the commanded modes explains the record: RL named, its size within 10 %,
the modes right.
"""
from __future__ import annotations

import numpy as np
import pytest

from _robust_runs import campaign_run, mode_right_from

BUCK_499 = {"C": 4.626499881450567e-05, "L": 0.0009795532376702441, "R": 5.0995344514393635,
            "RL": 0.05028435760074349, "Rd": 0.05063198617269116, "Rs": 0.03016578000037616,
            "Vin": 12.53021185799847}
BUCK_41 = {"C": 4.8074460346721084e-05, "L": 0.0010283083424492663, "R": 4.993644685398756,
           "RL": 0.04946091396315941, "Rd": 0.0487125191751324, "Rs": 0.030923525977919676,
           "Vin": 12.079078388949993}

CASES = [
    # system, plant, noise seed, (parameter, value after the onset), onset, profile, true size
    ("buck_converter", BUCK_499, 2570919451543914170, ("RL", 39.74723911786982),
     0.0010256154285458352, 0, 793.9447823573963),
    ("buck_converter", BUCK_41, 5034676428540336793, ("RL", 19.0576133667265),
     0.0032822507969973, 0, 380.15226733452994),
]


@pytest.mark.parametrize("system, par, seed, comp, onset, profile, size", CASES)
def test_component_named_and_modes_tracked_on_its_model(system, par, seed, comp, onset,
                                                        profile, size):
    phys, r = campaign_run(system, parameters=par, noise_seed=seed, component=comp,
                           onset=onset, input=profile)
    label = f"component:{comp[0]}"
    assert r.diagnosed == label
    assert mode_right_from(r, phys, onset) >= 0.99
    e = r.estimates[0]
    assert e["candidate"] == label and e["kind"] == "parameter"
    assert abs(e["size"] - size) <= 0.1 * size
    assert abs(e["onset"] - onset) <= 0.05 * onset
    assert np.isfinite(e["std"]) and e["std"] > 0
    # the disagreement was the parameter's effect on the nominal filters
    assert not [d for d in r.discrete_faults if d.time >= e["onset"]]


PAPER_8 = {"Cy": 1.5319980889884626e-06, "J": 4.220211902161809e-05, "La": 0.05417804058510496,
           "R": 9414.143087403358, "Ra": 4.110513970788161, "S": 0.9544449407711962,
           "Ua": 47.65437105137741, "f": 0.0002473980316402607, "g": 9.542595441142536,
           "k": 0.0020093797362512687, "rho": 977.0437717588502}


def test_stuck_switch_not_taken_for_a_component():
    """The paper's valve stuck closed (run 8 of models/campaigns/paper_robust.yaml): the
    first pass follows the plant (closed) and reports the missed openings. The valve's
    resistance many times nominal on the commanded modes explains the record as well
    (log-likelihood ratio ~0 where the two mode sequences differ), not better: the stuck
    switch stays the diagnosis and the modes the first pass's."""
    from bondgraph.faults import SwitchStuck

    onset = 4.543926169131666
    phys, r = campaign_run("paper", parameters=PAPER_8, noise_seed=3074133038394964242,
                           faults=[SwitchStuck("valve", start=onset, state="off")],
                           onset=onset, input=0)
    assert mode_right_from(r, phys, onset) >= 0.99
    assert r.diagnosed is None
    assert not [e for e in r.estimates if e.get("kind") == "parameter"]
    named = [d.candidate for d in r.discrete_faults if d.candidate]
    assert named and set(named) == {"switch:valve"}
