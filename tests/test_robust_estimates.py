"""The robust method's fault-size estimates: the kind of a sensor fault and its size
(campaign draws, 2-3 plants).

Each case is one stored draw of the 1000-run campaigns (``models/campaigns/
<system>_robust.yaml``, run number in the comment), rebuilt by
``_robust_runs.campaign_run`` and diagnosed as ``hybond campaign`` does. All fail
on session 9's code.

- A sensor gain's fit reads the fault as ``d'`` times the reading, noise and all:
  on a reading that is mostly the fault (a bias on a level or a speed near zero) a
  ``d'`` near 1 cancels the sensor's own noise, which a bias cannot, and the gain
  won by the noise it cancelled (a bias of 186 rad/s read as a gain of 1.0004; a
  level bias of 0.63 m as a gain of 0.96). The gain's cost now adds back that
  share of its reading's noise energy, and a ``d'`` within the margin of 1 is no
  finite gain.
- The detector's onset (the CUSUM's last zero) is often a sample early for a
  step; the onset is now also searched forward to the sample by the GLR.
- A sensor gain's size was reported as ``d' = g / (1 + g)``, its share of the
  reading, not the gain ``g`` (an h1 gain of +551 % read as 0.85).
- A large parameter change: the model-based size search stopped at 6 times the
  first-order size (an armature resistance 33 times nominal read as 12 times).
- Only the best candidate had a size: for a group the data cannot split (the
  paper's supply bias and armature resistance) the other members had none. Every
  candidate of the final set now gets its size under its own hypothesis, and a
  campaign counts it only where the first named is in the truth's group.
"""
from __future__ import annotations

import pytest

from _robust_runs import campaign_run
from bondgraph.faults import SensorBias, SensorGain

DRIVETRAIN_220 = {"J1": 0.0019348015086128626, "J2": 0.0005230919403775015,
                  "K": 0.05220908774179766, "La": 0.0020092588492943734,
                  "Ra": 0.5191871009030921, "V0": 24.886266209185372,
                  "b1": 0.00010451902010203083, "b2": 0.001975518726138422}
DRIVETRAIN_33 = {"J1": 0.0019260237378245617, "J2": 0.0005241391443458615,
                 "K": 0.05008006954033593, "La": 0.0019103261418856223,
                 "Ra": 0.4894430593379021, "V0": 25.059849433927525,
                 "b1": 9.583138732885436e-05, "b2": 0.00198682732675864}
TANKS_808 = {"A1": 0.007764078301554573, "A2": 0.008163173359604476,
             "Qp": 6.187165237442803e-05, "R1": 10161.643403036873, "R13": 1542.2996768933153,
             "R2": 1438.6284948538696}
TANKS_610 = {"A1": 0.007464756360630857, "A2": 0.00797879806033705,
             "Qp": 5.9986294012753276e-05, "R1": 9500.724132319121, "R13": 1515.8639555353711,
             "R2": 1533.3163967969701}

# (system, parameters, noise seed, fault, input profile, kind, true size)
SENSOR = [
    # run 220: w2 + 186 rad/s from 0.47 s, the load shaft at rest; session 9: gain 1.0004
    ("drivetrain_clutch", DRIVETRAIN_220, 7246147332391898219,
     SensorBias("w2", 0.470926044145056, offset=186.415739261535), 1, "bias",
     186.415739261535),
    # run 808: h2 + 0.63 m from 32.12 s, the detector's onset one sample early;
    # session 9: gain 0.96 (the noise it cancels), with the noise added back: a drift
    # of 6.3 m/s (the one kind that fits a step one sample late)
    ("two_tanks_valve", TANKS_808, 8299917500541507750,
     SensorBias("h2", 32.1211241493626, offset=0.63151384346054), 0, "bias",
     0.63151384346054),
    # run 610: h1 reads 6.51 x from 77.3 s (gain +551 %); session 9: bias 1.6 m
    ("two_tanks_valve", TANKS_610, 57558799108328447,
     SensorGain("h1", 77.3428515016832, factor=6.50854475340319), 1, "gain",
     5.50854475340319),
]


@pytest.mark.parametrize("system, par, seed, fault, profile, kind, size", SENSOR)
def test_sensor_fault_kind_and_size(system, par, seed, fault, profile, kind, size):
    phys, r = campaign_run(system, parameters=par, noise_seed=seed, faults=[fault],
                           onset=fault.start, input=profile)
    label = f"sensor:{fault.target}"
    assert r.diagnosed == label
    e = r.estimates[0]
    assert (e["candidate"], e["kind"]) == (label, kind)
    assert e["size"] == pytest.approx(size, rel=0.1)
    assert 0 < e["std"] < 0.1 * abs(size)
    if kind == "gain":
        # the share of the reading the fit reads is kept beside the gain
        assert e["reading_share"] == pytest.approx(size / (1 + size), rel=0.1)


def test_parameter_size_search_goes_past_its_first_grid():
    # run 33: Ra at 33 x nominal from 1.30 s; session 9 read 11.0 (the grid's end)
    size = 31.9752786426621
    phys, r = campaign_run("drivetrain_clutch", parameters=DRIVETRAIN_33,
                           noise_seed=2628805901482503699, component=("Ra", 16.487639321331),
                           onset=1.29784767455664, input=1)
    e = r.estimates[0]
    assert (e["candidate"], e["kind"]) == ("component:Ra", "parameter")
    assert e["size"] == pytest.approx(size, rel=0.1)
    assert e["linear_size"] < 6 * size / 10      # the first-order reading is far off
    assert 0 < e["std"] < 0.1 * size


PAPER_88 = {"Cy": 1.6046938901723049e-06, "J": 4.216331803788378e-05, "La": 0.05241094789444947,
            "R": 10128.468880208655, "Ra": 3.9818458399780434, "S": 0.9922277034706135,
            "Ua": 49.328434569771176, "f": 0.00024718696752979867, "g": 9.460130606143732,
            "k": 0.002030192299397455, "rho": 1009.2753435488863}
DRIVETRAIN_75 = {"J1": 0.0019412255100180057, "J2": 0.0004878672671285484,
                 "K": 0.05039504705600977, "La": 0.0020580854039415684,
                 "Ra": 0.5107956927728742, "V0": 23.999839277243623,
                 "b1": 0.00010277687535164456, "b2": 0.001939278303409159}


def _alternative(r, label):
    return next(e for e in r.estimates if e["candidate"] == label)


def test_every_candidate_the_data_cannot_tell_apart_gets_its_own_size():
    # run 88: U - 13.0 V from 6.51 s; the supply's bias and the armature resistance
    # are one group of the paper's signature matrix, the fit names Ra first
    from bondgraph.faults import ActuatorBias

    phys, r = campaign_run("paper", parameters=PAPER_88, noise_seed=5649273307913006238,
                           faults=[ActuatorBias("U", 6.512807, offset=-12.993021)],
                           onset=6.512807, input=1)
    first = r.estimates[0]
    assert first["candidate"] == r.candidates[-1][1][0] == "component:Ra"
    assert not first.get("alternative")
    e = _alternative(r, "actuator:U")
    assert e["alternative"] and e["kind"] == "bias"
    assert e["size"] == pytest.approx(-12.993021, rel=0.1)
    # one estimate per candidate of the final set, the named one first
    assert [x["candidate"] for x in r.estimates] == r.candidates[-1][1]


def test_a_parameter_alternative_is_sized_by_the_model():
    # run 75: b2 at 93 x nominal from 2.76 s on the drivetrain; J2 named first
    phys, r = campaign_run("drivetrain_clutch", parameters=DRIVETRAIN_75,
                           noise_seed=8622814659020944298, component=("b2", 0.186763),
                           onset=2.755515, input=1)
    assert r.estimates[0]["candidate"] == "component:J2"
    e = _alternative(r, "component:b2")
    assert e["kind"] == "parameter" and "linear_size" in e
    assert e["size"] == pytest.approx(92.381595, rel=0.2)
    assert e["linear_size"] < 0.75 * e["size"]   # the first-order reading is far off


def test_a_campaign_counts_an_alternative_size_only_for_the_right_group():
    from types import SimpleNamespace

    from diagnosis.campaign.execute import _estimate

    res = SimpleNamespace(estimates=[
        {"candidate": "component:Ra", "kind": "parameter", "size": 0.5},
        {"candidate": "actuator:U", "kind": "bias", "size": -12.0, "alternative": True}])
    d = SimpleNamespace(label="actuator:U", true_size=-13.0)
    got = _estimate(res, d, in_group=True)
    assert got["estimate"] == -12.0 and got["estimate_error"] == pytest.approx(1 / 13)
    assert _estimate(res, d, in_group=False)["estimate"] != _estimate(res, d, in_group=False)["estimate"]
    d.label = "component:Ra"
    assert _estimate(res, d, in_group=False)["estimate"] == 0.5
