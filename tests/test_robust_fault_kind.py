"""A sensor bias's onset in the robust method (diagnosis.robust_isolate.onset_search).

``onset_search`` scored onsets on a grid W samples apart. A large step's likelihood
peaks at its onset sample (one sample off leaves the whole step on that sample's
innovation), so the best grid point was often a wrong mode, or a hypothesis that
denied a real switch just after the fault; the fit then ran on the wrong mode and
named a gain that absorbed the misfit (main a91fdd1: biases at 2-4x the minimal
detectable size within 10 % drivetrain 162/203, buck 134/248, tanks 56/131). The
step responses are now scored at every onset of the span, all at once
(``shifted_fit``), the best of them against the detector's onset at the chi-square
level of the maximum over the onsets scanned.

Each case is one stored draw of the 1000-run campaigns
(``models/campaigns/<system>_robust.yaml``, run number in the comment), rebuilt by
``_robust_runs.campaign_run``. On main each was named a gain of the right sensor, the
onset 37-68 samples early.

The last test (session 15): the modes tracked again on the reading the reported
estimate corrects, when the re-fit after an accommodation differs from it.
"""
from __future__ import annotations

import numpy as np
import pytest

from _robust_runs import campaign_run, mode_right_from
from bondgraph.faults import SensorBias, SensorGain

DRIVETRAIN_838 = {"J1": 0.0020836586722000694, "J2": 0.0004921684157151879,
                  "K": 0.05246220329434109, "La": 0.0019263032332133816,
                  "Ra": 0.5218854860197106, "V0": 25.11871012858055,
                  "b1": 9.936012149663796e-05, "b2": 0.0020087479948621046}
BUCK_726 = {"C": 4.75879583011135e-05, "L": 0.001044823780745282, "R": 5.122398344303862,
            "RL": 0.05174632953032097, "Rd": 0.04878915256711723, "Rs": 0.0314469565367819,
            "Vin": 12.374670058950247}
DRIVETRAIN_321 = {"J1": 0.002003617133541033, "J2": 0.0005097535465655985,
                  "K": 0.04762560211007924, "La": 0.0019100086622003323,
                  "Ra": 0.4781398277980841, "V0": 23.422053808487796,
                  "b1": 9.905724668852751e-05, "b2": 0.00202091557932131}
BUCK_653 = {"C": 4.626746322804985e-05, "L": 0.001036319933455172, "R": 5.245950827580758,
            "RL": 0.04993417023106125, "Rd": 0.04752082891063722, "Rs": 0.030510397794422724,
            "Vin": 11.535902057155962}

# (system, parameters, noise seed, input profile, sensor, onset, bias)
CASES = [
    # run 838: w1 265 rad/s low; main took the onset 57 samples early in the other
    # clutch mode and named a gain 0.85
    ("drivetrain_clutch", DRIVETRAIN_838, 7936091030072466689, 0, "w1",
     0.6672884582052419, -265.5439097874191),
    # run 726: iL 1.28 A low; main's onset (68 samples early) denied the transistor's
    # switch 20 samples after the fault and named a gain 1.77
    ("buck_converter", BUCK_726, 7275452739800027570, 1, "iL",
     0.0014639624439884303, -1.279181405595514),
    # run 321: w2 215 rad/s low; main took the onset 37 samples early in the other
    # clutch mode and named a gain 0.56
    ("drivetrain_clutch", DRIVETRAIN_321, 8861653525231392367, 1, "w2",
     0.9621955080957879, -214.5553067973513),
    # run 653: v 8.1 V low; main took the onset 56 samples early in the other transistor mode
    # and named a gain 3.32
    ("buck_converter", BUCK_653, 2976088955941285974, 0, "v",
     0.0034145348478580267, -8.134077760968815),
]


@pytest.mark.parametrize("system, par, seed, profile, sensor, onset, size", CASES)
def test_sensor_bias_onset_kind_and_size(system, par, seed, profile, sensor, onset, size):
    fault = SensorBias(sensor, onset, offset=size)
    phys, r = campaign_run(system, parameters=par, noise_seed=seed, faults=[fault],
                           onset=onset, input=profile)
    label = f"sensor:{sensor}"
    assert r.diagnosed == label
    e = r.estimates[0]
    assert e["candidate"] == label
    assert e["kind"] == "bias"
    assert abs(e["size"] - size) <= 0.1 * abs(size)
    # the estimate's onset within two samples of the truth
    dt = float(np.median(np.diff(r.t)))
    assert abs(e["onset"] - onset) <= 2 * dt
    # the modes tracked again on the reading corrected by the right kind (main,
    # after the onset: 0.49-0.95)
    assert mode_right_from(r, phys, onset) >= 0.93


def test_shifted_fit_equals_the_fit_from_each_onset():
    from diagnosis.robust_isolate import shifted_fit

    rng = np.random.default_rng(3)
    for L, m in ((1, 1), (7, 2), (40, 3)):
        nu = rng.standard_normal((L, m))
        w = rng.uniform(0.1, 2.0, (L, m))
        r = rng.standard_normal((L, m))
        num, den = shifted_fit(nu * w, w, r)
        for o in range(L):
            rr = r[:L - o]
            np.testing.assert_allclose(num[o], np.sum(rr * nu[o:] * w[o:]), rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(den[o], np.sum(rr * rr * w[o:]), rtol=1e-12, atol=1e-12)


DRIVETRAIN_191 = {"J1": 0.0019447310857715258, "J2": 0.00047786086603200656,
                  "K": 0.048743056588322266, "La": 0.001916424558836723,
                  "Ra": 0.4801459302039454, "V0": 24.96764331734054,
                  "b1": 0.00010370856629032121, "b2": 0.002082757502142951}
DRIVETRAIN_72 = {"J1": 0.0019013623691645704, "J2": 0.00048766563928212883,
                 "K": 0.048343751919440146, "La": 0.002083618959588813,
                 "Ra": 0.5057594312224722, "V0": 23.83561385508706,
                 "b1": 0.00010231306303846202, "b2": 0.0020188128121793407}
TANKS_354 = {"A1": 0.007971116238085234, "A2": 0.007654223882623751,
             "Qp": 6.224126902113308e-05, "R1": 9691.429553217991,
             "R13": 1560.2026713956227, "R2": 1430.2490214163872}
BUCK_222 = {"C": 4.847208950119253e-05, "L": 0.0009553937320233858, "R": 5.234919888455223,
            "RL": 0.0524184495831064, "Rd": 0.04925240726109305, "Rs": 0.028970810732713508,
            "Vin": 11.573066082901436}

# (system, parameters, noise seed, input profile, sensor, onset, factor)
GAINS = [
    # run 191: w1 read at -0.11 times; with the onset right, the fit window ran past
    # an unseen clutch switch, and a window no fault explains (1.5 M on 3 924 weighted
    # samples) set the rate that let a w2 gain lead the next one: w2 was named (main,
    # onset 52 samples early: w1 named, the gain 1.25 for -1.11, mode right 0.63)
    ("drivetrain_clutch", DRIVETRAIN_191, 7694034077556331978, 0, "w1",
     0.8629773686857214, -0.11206036547881548),
    # run 72: w2 read at -2.58 times: a gain of -3.58, whose corrected reading the
    # accommodation refused (a gain <= -1); main sized it 15.6 (mode right 0.73)
    ("drivetrain_clutch", DRIVETRAIN_72, 4691126561455318765, 1, "w2",
     1.1206823451003902, -2.5770577174484925),
    # run 354: h1 read at -3.23 times; main sized it 35.6
    ("two_tanks_valve", TANKS_354, 7018478680263000583, 0, "h1",
     56.20956993756712, -3.228370016007754),
    # run 222: iL read at 0.068 times; main sized it -1.14 for -0.93 (mode right 0.82)
    ("buck_converter", BUCK_222, 6447017313852176856, 0, "iL",
     0.0033662000716292956, 0.06771380279905914),
]


@pytest.mark.parametrize("system, par, seed, profile, sensor, onset, factor", GAINS)
def test_sensor_gain_kind_size_and_modes(system, par, seed, profile, sensor, onset, factor):
    fault = SensorGain(sensor, onset, factor=factor)
    phys, r = campaign_run(system, parameters=par, noise_seed=seed, faults=[fault],
                           onset=onset, input=profile)
    label = f"sensor:{sensor}"
    assert r.diagnosed == label
    e = r.estimates[0]
    assert e["candidate"] == label and e["kind"] == "gain"
    # the gain g of a reading (1 + g) x: factor - 1
    assert abs(e["size"] - (factor - 1.0)) <= 0.1 * abs(factor - 1.0)
    assert mode_right_from(r, phys, onset) >= 0.93


BUCK_360 = {"C": 4.6759992377538805e-05, "L": 0.0009802649736109744, "R": 4.761178467720473,
            "RL": 0.05191679411649296, "Rd": 0.0516147334546172, "Rs": 0.028723793279759595,
            "Vin": 11.653699532153967}
DRIVETRAIN_548 = {"J1": 0.001949222966605958, "J2": 0.0004964983709704286,
                  "K": 0.049823761354980685, "La": 0.0019360445477326264,
                  "Ra": 0.5064576906000079, "V0": 23.477676636199075,
                  "b1": 9.997260728332635e-05, "b2": 0.002055377896565848}

REFIT_CASES = [
    # system, plant, noise seed, fault, onset, profile, kind, true size
    ("buck_converter", BUCK_360, 2464068347222893909,
     lambda o: SensorBias("iL", start=o, offset=1.633719489250886), 0.0012839646308103394, 1,
     "bias", 1.633719489250886),
    ("drivetrain_clutch", DRIVETRAIN_548, 7587849293600000496,
     lambda o: SensorGain("w1", start=o, factor=1.24247448784836), 0.404424034735734, 0,
     "gain", 0.242474487848357),
]


@pytest.mark.parametrize("system, par, seed, fault, onset, profile, kind, size", REFIT_CASES)
def test_modes_tracked_on_the_estimate_reported(system, par, seed, fault, onset, profile, kind,
                                                size):
    """After a sensor's accommodation the fault is fitted again on the modes its
    corrected reading gives; when that fit differs from the estimate accommodated, the
    modes are tracked again on it (``RobustDiagnoser.run``), so the modes reported are
    those of the reading the reported estimate corrects.

    Stored draws of the 1000-run campaigns (``models/campaigns/<system>_robust.yaml``),
    rebuilt by ``_robust_runs.campaign_run``. On main (6dfcea4) the re-fit's estimate
    was reported with the first estimate's modes:
    - buck 360, an iL bias of +1.63 A, first fitted as a gain of +1.68 on a window
      shorter than one switching period (the current stays in its 0.75-1.25 A band).
      Dividing the reading by 2.68 squeezed the band under the turn-off threshold, and
      the tracker stayed "on" to the end: mode right 0.58, with the re-fit's bias
      reported;
    - drivetrain 548, a w1 reading 1.24 times the speed, first fitted as a bias of
      74 rad/s: mode right 0.56, with the re-fit's gain reported.
    """
    phys, r = campaign_run(system, parameters=par, noise_seed=seed, faults=[fault(onset)],
                           onset=onset, input=profile)
    label = f"sensor:{fault(onset).target}"
    assert r.diagnosed == label
    e = r.estimates[0]
    assert e["candidate"] == label and e["kind"] == kind
    assert abs(e["size"] - size) <= 0.1 * abs(size)
    assert mode_right_from(r, phys, onset) >= 0.97


@pytest.mark.parametrize("system, par, seed, fault, onset, profile, kind, size", REFIT_CASES)
def test_failed_retrack_keeps_one_rounds_estimate_and_modes(monkeypatch, system, par, seed,
                                                            fault, onset, profile, kind, size):
    """A re-fit whose corrected reading is not consistent after a round that tracked
    the modes again (review15 L5): the estimate reported is the last one whose modes
    were tracked, with those modes (before: the failed re-fit's estimate, reported with
    the previous round's modes).

    The same two draws as above (each re-fitted as the right kind, and tracked again on
    it); the next round's re-fit is made a drift of the same size here, its window
    explained to its end, and its corrected reading refused, as a third kind's would
    be."""
    import diagnosis.robust as R

    real_track, real_isolate = R.retrack_corrected, R.isolate
    calls: list = []          # (estimate, result) of each retrack_corrected

    def retrack(*a, **k):
        e = a[9]
        out = None if e["kind"] == "drift" else real_track(*a, **k)
        calls.append((dict(e), out))
        return out

    def isolate(*a, **k):
        c, e = real_isolate(*a, **k)
        if e is not None and sum(o is not None for _, o in calls) >= 2:
            # the round after a re-tracking on the re-fit: another kind, whose window
            # its fit explains to its end (drivetrain 548's bias there is cut short)
            e = dict(e, kind="drift")
            a[0]._fit_cut = False
        return c, e

    monkeypatch.setattr(R, "retrack_corrected", retrack)
    monkeypatch.setattr(R, "isolate", isolate)
    phys, r = campaign_run(system, parameters=par, noise_seed=seed, faults=[fault(onset)],
                           onset=onset, input=profile)
    assert [c[0]["kind"] for c in calls][-1] == "drift"        # the case was reached
    tracked_e, tracked = next((e, o) for e, o in reversed(calls) if o is not None)
    e = r.estimates[0]
    assert e["kind"] == tracked_e["kind"] == kind
    assert e["size"] == tracked_e["size"]
    names = list(r.mode_names) + [None]
    assert list(r.mode_estimate) == [names[i] for i in tracked[0]]


BUCK_847 = {"C": 4.5988236765525995e-05, "L": 0.000977749169957899, "R": 4.866959757383525,
            "RL": 0.05143511088349002, "Rd": 0.05008499852821252, "Rs": 0.02919453446737855,
            "Vin": 11.700797019842748}


def test_supply_bias_against_the_current_sensor_fit():
    """A sensor estimate whose corrected reading the modes do not explain is tried
    against an actuator's bias fitted on the record (``robust_accommodate.rival_input``).

    Buck 847 (``models/campaigns/buck_converter_robust.yaml``): the supply 75.8 V high
    from 1.0 ms. The transistor's on-time falls to a few samples, on which an iL bias
    of 0.10 A fits the window; its corrected reading is not consistent, and on main
    (395d799) iL was named with the modes tracked without it: mode right 0.28. The
    supply's bias explains the record far better (its log-likelihood ratio is
    thousands against the level log(N / alpha)), and its modes are right on 0.99 of
    the samples."""
    from bondgraph.faults import ActuatorBias

    onset, size = 0.00100114711685836, 75.8257176703907
    phys, r = campaign_run("buck_converter", parameters=BUCK_847,
                           noise_seed=7820215022429201445,
                           faults=[ActuatorBias("Vs", onset, offset=size)], onset=onset, input=0)
    assert r.diagnosed == "actuator:Vs"
    e = r.estimates[0]
    assert e["candidate"] == "actuator:Vs" and e["kind"] == "bias"
    # the size: only its sign and order here (the modes the tracker holds through
    # the short on-times, or the guards' modes where they explain the record better:
    # tests/test_robust_guarded.py)
    assert 0.5 * size <= e["size"] <= 2.0 * size
    # the sensor's estimate stays on offer as an alternative
    assert any(a["candidate"] == "sensor:iL" for a in r.estimates[1:])
    assert mode_right_from(r, phys, onset) >= 0.97
    # candidates over time name the supply first
    assert r.candidates[-1][1][0] == "actuator:Vs"


TANKS_355 = {"A1": 0.007485457012186141, "A2": 0.007697512551172577,
             "Qp": 6.117825313469512e-05, "R1": 10250.257407974412,
             "R13": 1481.460748964582, "R2": 1485.821818523304}
TANKS_519 = {"A1": 0.00804767875010762, "A2": 0.008108376741020914,
             "Qp": 5.9825303088638955e-05, "R1": 10282.808086025454,
             "R13": 1570.9418500394224, "R2": 1454.8127512249375}


def test_pump_fault_against_a_level_sensor_fit_and_a_sensor_that_stands():
    """The same rival on the two tanks (``models/campaigns/two_tanks_valve_robust.yaml``).

    - Run 355: the pump delivers -0.23 times its command from 54 s (the flow reversed).
      An h2 drift fitted the window, its corrected reading not consistent; main
      (395d799) named the valve (first) and then h2, with the modes tracked without h2:
      mode right 0.45. The pump's bias explains the record: it is named, mode right
      >= 0.97.
    - Run 519: h1 reads -0.76 times the level from 84 s, fitted as a bias of -0.68
      whose corrected reading is not consistent. The rival must beat the sensor at its
      better kind (the gain that removes the same level, ``other_kind``): h1 stays
      named (against the bias alone, a pump bias had won)."""
    from bondgraph.faults import ActuatorGain

    onset = 54.4058712555107
    phys, r = campaign_run("two_tanks_valve", parameters=TANKS_355,
                           noise_seed=2585233215986542775,
                           faults=[ActuatorGain("Q1", onset, factor=-0.230692758435264)],
                           onset=onset, input=0)
    assert r.diagnosed == "actuator:Q1"
    assert mode_right_from(r, phys, onset) >= 0.97
    onset = 84.4885291706383
    phys, r = campaign_run("two_tanks_valve", parameters=TANKS_519,
                           noise_seed=2900480678667655455,
                           faults=[SensorGain("h1", onset, factor=-0.763019331515195)],
                           onset=onset, input=0)
    assert r.diagnosed == "sensor:h1"
    assert mode_right_from(r, phys, onset) >= 0.97
