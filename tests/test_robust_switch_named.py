"""A stuck clutch named first by the robust method, not a speed sensor's gain
(issue 11: isolated first >= 95 %; ``robust_modes.gain_unseen``).

``robust_modes.switch_or_fault`` weighs a switch the residuals found while its guard
did not hold against the best single continuous fault on the source mode. A sensor gain's response is the reading itself, so a fit with
``c = d / (1 + d) -> 1`` reads the sensor as all fault and explains any excursion of
that output, its noise included. The drivetrain's clutch stuck on before its commanded
engagement makes w2 jump to the shared speed: the fit "w2 gain -286" beat the engaged
mode over the rest of the record, the switch was held back as a fault and the isolation
named w2 (8 of 61 stuck-on runs of the 1000-run campaign, all at or above the
detectable size). Such a fit leaves an implied true signal within the sensor's noise:
it is no candidate there.

Each case is one stored draw of the 1000-run campaign
(``models/campaigns/drivetrain_clutch_robust.yaml``, run number in the comment),
rebuilt by ``_robust_runs.campaign_run``.
"""
from __future__ import annotations

import numpy as np
import pytest

from _robust_runs import campaign_run, mode_right_from, setup
from bondgraph.faults import SwitchStuck
from diagnosis.campaign.execute import diagnosed
from diagnosis.robust_modes import gain_unseen

DRIVETRAIN_51 = {"J1": 0.0020353523047045956, "J2": 0.000511744191152085,
                 "K": 0.04750326440599479, "La": 0.001902250231358465,
                 "Ra": 0.5197218427464274, "V0": 24.754917408765465,
                 "b1": 0.00010081139697899507, "b2": 0.00200057657022414}
DRIVETRAIN_405 = {"J1": 0.0020319928519688265, "J2": 0.000484024474426829,
                  "K": 0.05080493935696363, "La": 0.0019525998487507593,
                  "Ra": 0.5058992099503579, "V0": 23.991170621609115,
                  "b1": 0.00010212113159776866, "b2": 0.0020599893980024916}

# (system, parameters, noise seed, fault, input profile, label)
CASES = [
    # run 51: the clutch stuck on at 0.487 s, before its commanded engagement; the
    # engagement's jump was read as a w2 gain of -286 (main: sensor:w2 named alone,
    # mode right 12 %)
    ("drivetrain_clutch", DRIVETRAIN_51, 8214606032387502174,
     SwitchStuck("clutch", start=0.48720877613899, state="on"), 1, "switch:clutch"),
    # run 405: the same at 0.537 s on the other input profile (main: sensor:w2 alone,
    # mode right 13 %)
    ("drivetrain_clutch", DRIVETRAIN_405, 5711330101955850431,
     SwitchStuck("clutch", start=0.537284678226891, state="on"), 0, "switch:clutch"),
]


@pytest.mark.parametrize("system, par, seed, fault, profile, label", CASES)
def test_stuck_switch_is_named_first(system, par, seed, fault, profile, label):
    phys, r = campaign_run(system, parameters=par, noise_seed=seed, faults=[fault],
                           onset=fault.start, input=profile)
    named = [n for _, n in diagnosed(r, label).named]
    assert named and named[0] == label
    # nothing is isolated beside it: the plant's only fault is the switch
    assert not any(n.startswith(("sensor:", "actuator:", "component:")) for n in named)
    # reported after the onset, and the modes follow the stuck plant (a few samples
    # of the switch's onset estimate apart)
    kinds = [d for d in r.discrete_faults if d.candidate == label]
    assert kinds and min(d.time for d in kinds) >= fault.start
    assert mode_right_from(r, phys, 0.0) >= 0.99
    assert mode_right_from(r, phys, fault.start) >= 0.95


@pytest.mark.parametrize("scenario", ["drivetrain_noise", "two_tanks_noise"])
def test_gain_unseen_only_where_the_reading_is_all_fault(scenario):
    import bondgraph

    sc, D = setup(scenario)
    tr = bondgraph.simulate(sc.model, sc.t_end, sc.dt, x0=sc.x0, noise=sc.noise, seed=3,
                            mode0=sc.mode0)
    y = np.asarray(tr.y_measured, float)
    sd = np.asarray(D.noise_std, float)
    for j, o in enumerate(D.output_names):
        rms = float(np.sqrt(np.mean(y[:, j] ** 2)))
        assert rms > 10 * sd[j] > 0
        key = (f"sensor:{o}", "gain")
        # the fit c = d / (1 + d) of every gain factor 1 + d a sensor could have
        # read the plant with (negative ones too): the true signal y / (1 + d) stands
        # clear of the noise
        for g in (-1.22, -0.3, 0.2, 0.5, 2.0, 4.0):
            c = (g - 1.0) / g
            assert not gain_unseen(D, key, c, y)
        # a fit that leaves a true signal within the noise reads the sensor as all fault
        for share in (0.0, 0.5, 0.99):
            assert gain_unseen(D, key, 1.0 - share * sd[j] / rms, y)
            assert gain_unseen(D, key, 1.0 + share * sd[j] / rms, y)
        # other kinds are never refused
        assert not gain_unseen(D, (f"sensor:{o}", "bias"), 1.0, y)


@pytest.mark.parametrize("scenario", ["drivetrain_noise", "two_tanks_noise"])
def test_gain_unseen_level_is_the_false_alarm_rate(scenario):
    # with no true signal at all (the reading is the sensor's noise) the worst fit
    # c = 0 leaves the noise itself as the implied signal: it is kept (read as a
    # gain) on at most a share alpha of windows, and a true signal standing clear of
    # the noise's chi-square level is kept on every window
    sc, D = setup(scenario)
    sd = np.asarray(D.noise_std, float)
    alpha = D.options.alpha
    rng = np.random.default_rng(7)
    m, trials = sd.size, 400
    for j, o in enumerate(D.output_names):
        key = (f"sensor:{o}", "gain")
        for L in (20, 200, 2000):
            kept = sum(not gain_unseen(D, key, 0.0, rng.normal(0.0, 1.0, (L, m)) * sd)
                       for _ in range(trials))
            # Binomial(400, alpha): mean 4 for alpha = 0.01; 14 is 5 std above it
            assert kept <= trials * alpha + 5 * np.sqrt(trials * alpha), (o, L, kept)
            # one noise std as the threshold (a judgement) kept about half of them
            assert kept < trials / 4
            # a constant true signal of 1.5 noise std on top of the noise (a mean
            # square of 3.25 sd^2, far above the level on 200 or more samples)
            if L >= 200:
                kept = sum(not gain_unseen(
                    D, key, 0.0, (rng.normal(0.0, 1.0, (L, m)) + 1.5) * sd)
                    for _ in range(trials))
                assert kept == trials
