"""A switch the residuals found into a mode the automaton leaves at once is a blip
(diagnosis.robust_modes: ``drop_blips``' reflex return, ``modes``' disagreements).

A sensor's step can make another mode's filter fit better for a few samples: the
starter's current read 28 A low in "run" makes the "start2" filter (a starting
resistor in) the cheaper for a window, and the residuals switch there, a switch the
automaton does not have. But the speed is far above the 90 rad/s guard back to
"run", which holds on the "start2" filter's prediction from the first sample: the
tracker is back in "run" three samples later, by that guard. Such a pair was kept
(``drop_blips`` drops only a pair the residuals alone made): its pause hid the
step from the detection, and its disagreement with the automaton, ``switch:byp2``,
was named first. The plant never stayed in "start2" (the automaton would have left
it the moment it entered): the pair is the fault's blip, no pause, no disagreement.
"""
from __future__ import annotations

import numpy as np
import pytest

from _robust_runs import campaign_run
from bondgraph.faults import SensorBias
from diagnosis.campaign.execute import diagnosed
from diagnosis.result import Switch
from diagnosis.robust_modes import drop_blips

STARTER_983 = {"J": 0.019048401341708317, "K": 0.10066298073308595, "La": 0.004923838621463135,
               "R1": 0.7927147499792101, "R2": 0.3937936553202523, "Ra": 0.19639870356845124,
               "Rs": 0.048960965713146454, "U0": 23.63326212963726, "b": 0.01993876411703207}


def test_starter_current_step_that_moved_the_residuals_is_named():
    # run 983 of models/campaigns/dc_motor_starter_robust.yaml: the current reads
    # -28.0 A off (1.29x the reported size) from 2.252 s, in "run" (main: run ->
    # start2 at the step, back by the guard 4 ms later; detected at 4.0 s, when the
    # supply stops, and named switch:byp2 then component:K)
    fault = SensorBias("i", 2.25199508341653, offset=-28.0479511902184)
    phys, r = campaign_run("dc_motor_starter", parameters=STARTER_983,
                           noise_seed=5098073605780553331, faults=[fault], onset=fault.start)
    k = int(np.searchsorted(r.t, fault.start))
    alarms = np.asarray(r.alarms).any(axis=1)
    assert alarms.any() and not alarms[:k].any()
    assert int(np.argmax(alarms)) - k <= 4
    named = [n for _, n in diagnosed(r, "switch").named]
    assert named == ["sensor:i"]
    est = np.array([str(m) for m in r.mode_estimate], dtype=object)
    truth = np.array([str(m) for m in phys], dtype=object)
    assert float(np.mean(est == truth)) >= 0.99


def _switches(spec, dt=1e-3):
    return [Switch(k * dt, k * dt, a, b, by_prior=g) for k, a, b, g in spec]


T = np.arange(1000) * 1e-3


@pytest.mark.parametrize("spec, reflex, asked, dropped", [
    # residual a -> b, back by a guard that held from the entry: dropped
    ([(100, "a", "b", False), (104, "b", "a", True)], [False, True], [False, False], True),
    # the way back through a third mode, each guard holding from its entry
    ([(100, "a", "b", False), (103, "b", "c", True), (106, "c", "a", True)],
     [False, True, True], [False, False, False], True),
    # a guard back that held only later: the plant stayed in b (a real stay)
    ([(100, "a", "b", False), (104, "b", "a", True)], [False, False], [False, False], False),
    # a switch the automaton asked for: not a fault's blip
    ([(100, "a", "b", False), (104, "b", "a", True)], [False, True], [True, False], False),
    # back after the span
    ([(100, "a", "b", False), (140, "b", "a", True)], [False, True], [False, False], False),
    # the residuals go the same way again at once: the plant is there (a switch
    # failed: campaign run 25, the starter's bypass byp2 opening by itself in "run")
    ([(100, "a", "b", False), (104, "b", "a", True), (110, "a", "b", False)],
     [False, True, False], [False, False, False], False),
    # a reflex guard switch elsewhere, not back to the source
    ([(100, "a", "b", False), (103, "b", "c", True)], [False, True], [False, False], False),
])
def test_drop_blips_reflex_return(spec, reflex, asked, dropped):
    sw = _switches(spec)
    est = np.zeros(T.size, int)
    by_guard = [g for *_, g in spec]
    guardless = [(a, False) for a in asked]
    est2, kept = drop_blips(T, est, sw, by_guard, 20, guardless, reflex)
    assert (len(kept) == 0) == dropped
    if not dropped:
        assert kept == sw
    # without the reflex flags only a pair of residual switches is a blip (the old rule)
    _, kept0 = drop_blips(T, est, sw, by_guard, 20, guardless)
    assert kept0 == sw


@pytest.mark.parametrize("scenario", ["two_tanks_noise", "buck_noise", "drivetrain_noise",
                                      "starter_noise"])
def test_reflex_rule_leaves_a_fault_free_plants_switches(scenario, monkeypatch):
    """On a fault-free record of a plant off nominal (the scenario's noise), every call of
    ``drop_blips`` keeps what it kept without the reflex flags: a real switch followed
    by a guard's return is not read as a fault's blip (the two tanks' valve, the buck's
    hysteresis, the drivetrain's clutch, the starter's contactors)."""
    import diagnosis.robust_accommodate as ra
    import diagnosis.robust_modes as rm

    from _robust_runs import fault_free_record

    calls = []
    orig = rm.drop_blips

    def checked(t, est, switches, by_guard, span, guardless, reflex=None):
        out = orig(t, est, switches, by_guard, span, guardless, reflex)
        if reflex is not None:
            ref = orig(t, est, switches, by_guard, span, guardless)
            calls.append((len(switches), out[1] == ref[1]
                          and np.array_equal(np.asarray(out[0]), np.asarray(ref[0]))))
        return out

    monkeypatch.setattr(rm, "drop_blips", checked)
    monkeypatch.setattr(ra, "drop_blips", checked)
    sc, D, tr = fault_free_record(scenario, 11)
    D.run(tr.t, tr.u_nominal, tr.y_measured, x0=sc.x0, mode0=sc.mode0)
    assert calls and sum(n for n, _ in calls) >= 1
    assert all(same for _, same in calls)
