"""A sensor's jump that the tracker took for a switch is still detected at the step
(diagnosis.robust._jump_open).

The detection pauses around every switch, from the window it was decided on to the
new filter's settling. A sensor's step that makes the tracker switch at its onset
(its guard holds on the faulty reading, or another mode's costs win) was hidden by
that pause: by its end the filters had absorbed the step, and a level's bias on the
paper's closed tank (an integrator) shows in the other outputs only faintly. The
minimal detectable size the campaign draws against is the 3-sample rule's at the
step, so such runs were counted as misses at up to 3.8 times that size.

Each case is one stored draw of the 1000-run campaigns
(``models/campaigns/<system>_robust.yaml``, run number in the comment), rebuilt by
``_robust_runs.campaign_run``.
"""
from __future__ import annotations

import numpy as np
import pytest

from _robust_runs import campaign_run
from bondgraph.faults import SensorBias, SensorGain
from diagnosis.campaign.execute import diagnosed
from diagnosis.robust import _jump_open
from diagnosis.robust_options import RobustOptions

PAPER_105 = {"Cy": 1.648723849507337e-06, "J": 4.399738147633631e-05, "La": 0.05411057283663386,
             "R": 10191.366424435255, "Ra": 3.958955160939183, "S": 0.9550391120061892,
             "Ua": 48.56119862997846, "f": 0.000261092197094201, "g": 9.770439173795689,
             "k": 0.002066893414895228, "rho": 1049.2203342583273}
PAPER_643 = {"Cy": 1.5147928862473628e-06, "J": 4.119466326335605e-05, "La": 0.05505984986156093,
             "R": 10052.926255444248, "Ra": 3.989400119990872, "S": 1.0066955492142204,
             "Ua": 49.387948322181145, "f": 0.00026480421557657633, "g": 9.808335415796904,
             "k": 0.001950207628332489, "rho": 985.0792765204981}

STARTER_390 = {"J": 0.0209491917727917, "K": 0.10419607413988735, "La": 0.004900327003111858,
               "R1": 0.7780421230859192, "R2": 0.39745792586489137, "Ra": 0.20187850514524436,
               "Rs": 0.05218967955096424, "U0": 24.60133772822467, "b": 0.02057309399951896}
STARTER_180 = {"J": 0.020814750875264156, "K": 0.09618519255479903, "La": 0.0049270249918152995,
               "R1": 0.7746867851191541, "R2": 0.418292436232508, "Ra": 0.20245846930036301,
               "Rs": 0.05215817296335057, "U0": 22.94325961869279, "b": 0.019118845948724643}

# (system, parameters, noise seed, fault, input profile, label, least mode right)
CASES = [
    # run 105: the pump stalled with the tank at 1.48 m, just short of the valve's 1.5 m
    # guard; a -0.115 m level bias (1.06x the reported size) at 7.14 s made the tracker
    # switch to "open" on its costs at the step (main: never detected, modes 71 %)
    ("paper", PAPER_105, 5387374223624860415, SensorBias("l", 7.13743674732095,
                                                         offset=-0.11507306180057),
     0, "sensor:l", 0.99),
    # run 643: a -0.268 m level bias at 4.249 s steps the reading across the 0.8 m
    # guard 70 ms before the plant itself closes (main: the guard switch's pause hid the
    # step, never detected)
    ("paper", PAPER_643, 1967246998916449977, SensorBias("l", 4.24901633628691,
                                                         offset=-0.267673455730414),
     1, "sensor:l", 0.99),
    # run 390: a +15.7 rad/s speed bias (3.0x the reported size) at 6.3787 s, 1.3 ms
    # before the bypass closes at 45 rad/s: the step falls in that switch's pause, and
    # the other modes' filters never explain the current and the terminal voltage in
    # "start1" (a starting resistor apart), so a pause rule asking every filter to
    # explain every output before the step never opened (main: never detected; the
    # biased speed then crossed the 90 rad/s guard 0.44 s early, switch:byp2 named)
    ("dc_motor_starter", STARTER_390, 8950668346132249689,
     SensorBias("w", 6.37871820837167, offset=15.7268391668687), 0, "sensor:w", 0.99),
    # run 180: the speed reading scaled by 0.091 (gain -0.909, 2.4x) at 3.4128 s in
    # "run" drops it under the 20 rad/s guard back to "start1" at the step (main: the
    # guard switch's pause hid the step, switch:byp1 then component:J named)
    ("dc_motor_starter", STARTER_180, 376719132066167439,
     SensorGain("w", 3.41280673866933, factor=0.0908827744264781), 0, "sensor:w", 0.99),
]


@pytest.mark.parametrize("system, par, seed, fault, profile, label, least", CASES)
def test_sensor_jump_that_switched_the_tracker_is_detected(system, par, seed, fault, profile,
                                                           label, least):
    phys, r = campaign_run(system, parameters=par, noise_seed=seed, faults=[fault],
                           onset=fault.start, input=profile)
    k = int(np.searchsorted(r.t, fault.start))
    alarms = np.asarray(r.alarms).any(axis=1)
    assert alarms.any() and not alarms[:k].any()
    # at the step, by the 3-sample rule
    assert int(np.argmax(alarms)) - k <= RobustOptions().persistence + 1
    named = [n for _, n in diagnosed(r, "switch").named]
    assert named and named[0] == label
    est = np.array([str(m) for m in r.mode_estimate], dtype=object)
    truth = np.array([str(m) for m in phys], dtype=object)
    assert float(np.mean(est == truth)) >= least


def _z(N=200, M=2, m=3, seed=0):
    rng = np.random.default_rng(seed)
    return np.abs(rng.normal(0.0, 0.25, (N, M, m)))      # every filter explains (z <= 1)


def test_jump_open_a_step_after_a_clean_window():
    W, P, settle = 20, 3, 5
    z = _z()
    # a step of output 2: every mode fails at once, largest at the first sample
    z[100:106, :, 2] = np.array([4.0, 3.0, 2.0, 1.6, 1.2, 1.1])[:, None]
    got = _jump_open(z, W, P, settle)
    assert got[100:103, 2].all() and got.sum() == P


def test_jump_open_other_modes_need_explain_only_the_jumping_output():
    # the modes differ on output 0 (another configuration: mode 1's filter never
    # explains it while the plant is in mode 0), and output 2 jumps in every mode
    W, P, settle = 20, 3, 5
    z = _z()
    z[:, 1, 0] = 3.0
    z[100:106, :, 2] = np.array([4.0, 3.0, 2.0, 1.6, 1.2, 1.1])[:, None]
    got = _jump_open(z, W, P, settle)
    assert got[100:103, 2].all() and got.sum() == P
    # ... but some mode must explain every output: with none doing so, a fault
    # may be under way
    z[80:100, 0, 1] = 3.0
    assert not _jump_open(z, W, P, settle).any()


@pytest.mark.parametrize("case", ["ramp", "one_mode_explains", "fault_under_way", "short"])
def test_jump_open_refuses_what_a_switch_or_dynamics_make(case):
    W, P, settle = 20, 3, 5
    z = _z()
    if case == "ramp":
        # an excursion that grows (an actuator's step through the plant's dynamics)
        z[100:106, :, 2] = np.array([1.2, 1.6, 2.2, 3.0, 3.5, 4.0])[:, None]
    elif case == "one_mode_explains":
        # the target mode's filter keeps explaining (a real switch)
        z[100:106, 0, 2] = 4.0
    elif case == "fault_under_way":
        # an output was already unexplained within the window before
        z[100:106, :, 2] = 4.0
        z[90, :, 1] = 2.0
    else:
        # fewer than P samples beyond every bound
        z[100:102, :, 2] = 4.0
    assert not _jump_open(z, W, P, settle).any()


def _diagnoser(system):
    from diagnosis.campaign import execute as ex
    from diagnosis.campaign.spec import load_campaign
    from diagnosis.robust import RobustDiagnoser

    from _robust_runs import MODELS

    c = load_campaign(MODELS / "campaigns" / f"{system}_robust.yaml")
    models = ex._models(c)
    dg = next(d for d in c.diagnosers if d.method == "robust")
    opts = ex._robust_options(c, dg, models, dict(c.noise[0]))
    return RobustDiagnoser(models, c.model.automaton, noise=opts.noise, tolerance=opts.tolerance,
                           options=opts)


@pytest.mark.parametrize("system, expected", [
    # the valve changes no storage element's causality: the level is continuous
    ("paper", [True, True, True]),
    ("two_tanks_valve", [True, True]),
    # the clutch engaged merges the two inertias (their momentum is shared at once)
    ("drivetrain_clutch", [False, False, False]),
    # with both switches off the inductor is no state (its current drops to zero)
    ("buck_converter", [False, False]),
    # the bypass switches change the terminal voltage's equation, not the states
    ("dc_motor_starter", [True, True, True, False]),
])
def test_outputs_no_switch_can_make_jump(system, expected):
    assert _diagnoser(system)._continuous().tolist() == expected


@pytest.mark.parametrize("system, expected", [
    ("paper", [True, True, True]),
    ("two_tanks_valve", [True, True]),
    ("drivetrain_clutch", [True, True, True]),
    ("buck_converter", [True, True]),
    # vs = U - Rs i and vt = U - (Rs + Rst) i read the supply directly: a supply
    # bias steps them as a sensor's bias would (campaign runs 221, 750, 932: with
    # the jump rule open on vs, their supply biases were named sensor:vs, modes
    # 0.98 -> 0.45-0.79)
    ("dc_motor_starter", [True, True, False, False]),
])
def test_outputs_no_input_reaches_directly(system, expected):
    assert _diagnoser(system)._no_feedthrough().tolist() == expected
