"""The discrete faults reported after an accommodation (``robust_accommodate.accommodated``).

After an actuator or a component is isolated with a size, the modes are tracked
again with the fault accommodated (``retrack_input``, ``retrack_parameter``). When
the first pass's modes are consistent with the accommodated record too, they stand;
the disagreements with the automaton reported with them are those of the pass
whose modes are reported: the first pass's before the splice, and after it only
those the accommodated pass raises too (the same switch, within ``2 W + settle``
samples; else they are the isolated fault's effect on filters that do not know
it); the accommodated pass's once its filters settled after the onset, in the mode
the first pass reports there.

Each case is one stored draw of the 1000-run campaigns
(``models/campaigns/<system>_robust.yaml``, run number in the comment), rebuilt by
``_robust_runs.campaign_run``; main before this rule (0953aab) named another fault
first on each. They are all the DC motor starter's: the rule was A/B'd on every run
of the five systems' 1000-run campaigns that names an actuator or a component
(tanks 179, drivetrain 225, buck 230, starter 217, paper 223) and moved starter runs
only (92, 353, 224); the synthetic cases below test the rule itself, on no plant.
"""
from __future__ import annotations

import pytest

from _robust_runs import campaign_run
from bondgraph.faults import ActuatorBias, SwitchStuck
from diagnosis.campaign.execute import diagnosed

STARTER_224 = {"J": 0.019662321086705528, "K": 0.10191927475278145, "La": 0.005176560232655321,
               "R1": 0.7646999001803013, "R2": 0.3804522839803739, "Ra": 0.19055263587292834,
               "Rs": 0.04903661933449863, "U0": 24.067950063101296, "b": 0.019302624069610464}
STARTER_92 = {"J": 0.019675726244534904, "K": 0.1018869580271039, "La": 0.004971386338276921,
              "R1": 0.8244344116412791, "R2": 0.39652877813612813, "Ra": 0.1993990626862644,
              "Rs": 0.049420228835123675, "U0": 22.82831899071728, "b": 0.01933138453407317}
STARTER_590 = {"J": 0.020924394577010626, "K": 0.10275317928152039, "La": 0.005196204422691196,
               "R1": 0.8109114748703068, "R2": 0.3884326164918462, "Ra": 0.20411638769683066,
               "Rs": 0.04899519849164781, "U0": 23.06475970869147, "b": 0.02080866075324655}
STARTER_478 = {"J": 0.020593377667268424, "K": 0.10477093394901948, "La": 0.0048979803714529506,
               "R1": 0.7815749651708724, "R2": 0.38275512150494406, "Ra": 0.202917446583451,
               "Rs": 0.05085471565793816, "U0": 24.349801064917102, "b": 0.02047040736596596}

CASES = [
    # system, plant, noise seed, faults, component (parameter, value after the onset),
    # onset, input profile, the label named first
    # run 224: byp1 stuck open at 7.289 s, isolated as R2 (accommodated, the first
    # pass's modes stand); the byp1 disagreement the first pass raised at 7.293 s,
    # which the pass on the changed model still raises at 7.320 s (main: R2 first)
    ("dc_motor_starter", STARTER_224, 8803153214593689230,
     [SwitchStuck("byp1", 7.288611130492776, state="off")], None, 7.288611130492776, 0,
     "switch:byp1"),
    # run 92: R2 x 4.6 at 4.967 s; the pass on the changed model raised a byp1 missed
    # switch at 5.003 s in the run mode, where the standing first pass is not (in
    # start1 from 4.667 s on; main: switch:byp1 first, before R2 led at 6.33 s)
    ("dc_motor_starter", STARTER_92, 1595378550500364960, [], ("R2", 1.843099314015453),
     4.967359771112273, 0, "component:R2"),
    # run 590: the supply 1.72 V low at 2.741 s; the nominal filters' byp2 switch one
    # sample after the onset, before the detection, is the bias's effect: the
    # accommodated pass raises no disagreement (a rule that kept the first pass's
    # disagreements before the detection would name switch:byp2 first)
    ("dc_motor_starter", STARTER_590, 6506465193561963616,
     [ActuatorBias("U", 2.741155926127334, offset=-1.720289726303496)], None,
     2.741155926127334, 1, "actuator:U"),
    # run 478: the supply 2.12 V low at 2.702 s; the nominal filters' byp2 switch at
    # 2.705 s is the bias's effect; the accommodated pass's byp2 disagreement at
    # 7.824 s is another one (a rule that matched the two by the switch alone would
    # name switch:byp2 first)
    ("dc_motor_starter", STARTER_478, 3744953484238315979,
     [ActuatorBias("U", 2.7015841207574547, offset=-2.1241875716326484)], None,
     2.7015841207574547, 0, "actuator:U"),
]


@pytest.mark.parametrize("system, par, seed, faults, comp, onset, profile, label", CASES)
def test_disagreements_of_the_pass_whose_modes_are_reported(system, par, seed, faults, comp,
                                                            onset, profile, label):
    phys, r = campaign_run(system, parameters=par, noise_seed=seed, faults=faults,
                           component=comp, onset=onset, input=profile)
    named = [lab for _, lab in diagnosed(r, "switch").named]
    assert named and named[0] == label, named
    if not label.startswith("switch"):
        # the isolated fault explains the record: no disagreement is left at the
        # onset (the first pass's there were its effect)
        assert not [d for d in r.discrete_faults if onset <= d.time < onset + 1.0]


def _passes():
    """A record of 200 samples, the onset at 100, the detection at 104 (W 5, settle
    9: the second pass settled at 109, the splice at 91), a first pass in mode 0
    throughout and an accommodated one in mode 1 over samples 125-139, each with
    its discrete faults."""
    import numpy as np

    from diagnosis.result import DiscreteFault, Switch

    t = np.arange(200) * 0.01

    def df(k, lab):
        return DiscreteFault(float(t[k]), "unexpected-switch", lab, lab)

    first = ([0] * 200, [], [df(50, "switch:a"), df(101, "switch:b"), df(102, "switch:c"),
                             df(103, "switch:f")])
    est2 = [0] * 125 + [1] * 15 + [0] * 60
    second = (est2, [Switch(float(t[125]), float(t[125]), "m0", "m1"),
                     Switch(float(t[140]), float(t[140]), "m1", "m0")],
              [df(105, "switch:d"), df(120, "switch:c"), df(130, "switch:e"),
               df(180, "switch:f")])
    return t, first, second


@pytest.mark.parametrize("first_stands", [True, False])
def test_which_pass_disagreements_are_reported(first_stands):
    import numpy as np

    from diagnosis.robust_accommodate import accommodated, quiet_samples

    t, first, second = _passes()
    W, settle, k1, kd = 5, 9, 100, 104
    quiet = quiet_samples(t, k1, settle, W, second[1])
    expl2 = np.ones((200, 2, 1), dtype=bool)
    if not first_stands:
        expl2[:, 0] = False        # the first pass's mode no longer explains the record
    est, _, dfs = accommodated(t, k1, k1, settle, kd, W, quiet, expl2, first, second)
    got = [(round(d.time / 0.01), d.candidate) for d in dfs]
    if first_stands:
        assert est == first[0]
        # a: before the splice; b: after it, on a switch the accommodated pass does
        # not disagree on (the fault's effect); c: the accommodated pass raises it
        # too, 11 samples after its settling (reported once, at the first pass's
        # time); f: the accommodated pass's on that switch is another one, 71
        # samples later (the same one would be within 2 W + settle = 19); d: before the
        # accommodated pass settled; e: in a mode the reported pass is not in
        assert got == [(50, "switch:a"), (102, "switch:c"), (180, "switch:f")]
    else:
        assert est == second[0]
        # spliced: the first pass's before the splice, the accommodated pass's once
        # it settled from the detection on
        assert got == [(50, "switch:a"), (120, "switch:c"), (130, "switch:e"),
                       (180, "switch:f")]
