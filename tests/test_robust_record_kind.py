"""A sensor fault's kind over the whole record (diagnosis.robust_kind.record_kind).

On a reading that stays near one level over the isolation's window, a bias and a gain
are nearly one regressor, and the window chose the kind on a misfit: the two tanks'
level bias of -2.72 m (campaign run 179) was reported as a gain of -8.67, the buck's
output-voltage gain of +110 % (run 7) as a bias of 5.66 V and its inductor-current
bias of 1.02 A (run 22) as a gain of +110 %. Over the record from the onset the kinds
are far apart (the window's estimate costs the record 13 per output sample on the
tanks, the right kind 1.5), and the record's best kind, fitted there, replaces the
window's. Where the window's estimate explains the record (the paper's current-sensor
biases), or the other kind's corrected reading is not consistent (a tanks' h2 gain of
-9.3, whose record every kind misfits), the window's estimate stands. Each case is one
stored draw of the 1000-run campaigns, rebuilt by ``_robust_runs.campaign_run``; the
first three fail on main 28ab941 (no record fit of a sensor's kind).
"""
from __future__ import annotations

import pytest

from _robust_runs import campaign_run
from bondgraph.faults import SensorBias, SensorGain

TANKS_179 = {"A1": 0.00800329474186684, "A2": 0.007840960783614813, "Qp": 6.179303389471713e-05,
             "R1": 10289.150376335108, "R13": 1501.8238474995708, "R2": 1471.421500247378}
BUCK_7 = {"C": 4.5010777780395866e-05, "L": 0.00103152157813571, "R": 5.146681447463955,
          "RL": 0.04769725960509957, "Rd": 0.05026681348376686, "Rs": 0.0296572755222307,
          "Vin": 11.844580849704872}
BUCK_22 = {"C": 4.866345027092582e-05, "L": 0.0009759654425877444, "R": 5.210244055024952,
           "RL": 0.048640600587996394, "Rd": 0.0490489716258855, "Rs": 0.03036830117363081,
           "Vin": 11.751171611156845}
TANKS_11 = {"A1": 0.007699081457981779, "A2": 0.007968750840891993, "Qp": 5.8547660714927004e-05,
            "R1": 9583.480918131017, "R13": 1510.1074299600684, "R2": 1508.7010523466329}
PAPER_171 = {"Cy": 1.5693166362949487e-06, "J": 4.1381495582691145e-05, "La": 0.05299836627206763,
             "R": 9475.315614594081, "Ra": 4.1036565054538, "S": 0.9565764343808771,
             "Ua": 46.83869129589233, "f": 0.00026051625908812224, "g": 10.216659064947576,
             "k": 0.0020164570501291224, "rho": 1021.8158483104609}

# (system, parameters, noise seed, fault, input profile, window's kind, kind, true size)
MOVED = [
    ("two_tanks_valve", TANKS_179, 3393598130165773956,
     SensorBias("h1", 62.44764067350593, offset=-2.7162846117263078), 1, "gain", "bias",
     -2.7162846117263078),
    ("buck_converter", BUCK_7, 6263311135657923400,
     SensorGain("v", 0.0037227137454065424, factor=2.103499514035257), 0, "bias", "gain",
     1.103499514035257),
    ("buck_converter", BUCK_22, 3804163200074206905,
     SensorBias("iL", 0.0016232272962446092, offset=1.0195200039579437), 0, "gain", "bias",
     1.0195200039579437),
]


@pytest.mark.parametrize("system, par, seed, fault, profile, wkind, kind, size", MOVED)
def test_the_record_tells_a_bias_from_a_gain(system, par, seed, fault, profile, wkind, kind, size):
    _, r = campaign_run(system, parameters=par, noise_seed=seed, faults=[fault],
                        onset=fault.start, input=profile)
    e = r.estimates[0]
    assert e["candidate"] == f"sensor:{fault.target}"
    assert (e["window_kind"], e["kind"], e["source"]) == (wkind, kind, "record fit")
    # the window's size was of the wrong kind (far off as a number), the record's is
    # within a few per cent, and its error within its std and bound
    assert abs(e["window_size"] - size) > 0.08 * abs(size)
    assert e["size"] == pytest.approx(size, rel=0.05)
    assert 0 < e["std"] and abs(e["size"] - size) <= 4 * e["std"] + e["uncertainty_bound"]
    if kind == "gain":
        assert e["reading_share"] == pytest.approx(e["size"] / (1 + e["size"]))
    else:
        assert "reading_share" not in e and "equivalent_bias" not in e


STANDS = [
    # run 11: h2 reads -8.3 x the level from 37.9 s (gain -9.28); every kind misfits
    # the record along the modes (a drift fits it best), whose corrected reading the
    # modes do not explain: the window's gain stands
    ("two_tanks_valve", TANKS_11, 137850840113643667,
     SensorGain("h2", 37.86502099965815, factor=-8.283442131992157), 1, "gain",
     -9.283442131992157),
    # run 171: i - 8.06 A from 5.41 s; the window's bias explains the record (0.42 per
    # output sample): not refitted (there, the record's slow tolerance offset made a
    # gain of -0.69 fit as well)
    ("paper", PAPER_171, 245870355315883542,
     SensorBias("i", 5.4143024458233135, offset=-8.056040112415447), 0, "bias",
     -8.056040112415447),
]


@pytest.mark.parametrize("system, par, seed, fault, profile, kind, size", STANDS)
def test_the_window_estimate_stands_where_the_record_cannot_judge(system, par, seed, fault,
                                                                 profile, kind, size,
                                                                 monkeypatch):
    import diagnosis.robust as robust

    calls = []

    def spy(*args, **kw):
        got = record_kind(*args, **kw)
        calls.append(got)
        return got

    record_kind = robust.record_kind
    monkeypatch.setattr(robust, "record_kind", spy)
    _, r = campaign_run(system, parameters=par, noise_seed=seed, faults=[fault],
                        onset=fault.start, input=profile)
    e = r.estimates[0]
    assert calls == [None]
    assert (e["candidate"], e["kind"]) == (f"sensor:{fault.target}", kind)
    assert "source" not in e and "window_kind" not in e
    assert e["size"] == pytest.approx(size, rel=0.05)
