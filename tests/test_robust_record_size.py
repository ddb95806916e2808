"""A parameter fault's size over the whole record (diagnosis.robust_size.record_size).

The window's fit reads a large parameter change through its first-order response on
one mode: the two tanks' outlet R1 at 5.6 times nominal (campaign run 109) was sized
2.82 against a true 4.61 (39 % short) under the alternative ``component:R1`` (the
named candidate is the tank's area A1, of the same signature group); the paper's
armature resistance Ra +53 % (run 78) was 2.3 % off. The record's output-error fit,
the model following its own automaton and the tolerances fitted as a nuisance, sizes
both within a few tenths of a per cent, and rejects the group's other hypothesis
(A1 changed explains no record). Each case is one stored draw of the 1000-run
campaigns, rebuilt by ``_robust_runs.campaign_run``.
"""
from __future__ import annotations

import math

import pytest

from _robust_runs import campaign_run
from bondgraph.compiled import use_kernels

TANKS_109 = {"A1": 0.007527755092339914, "A2": 0.007950959021475303, "Qp": 6.295765730570071e-05,
             "R1": 9701.417059541038, "R13": 1521.9121182671784, "R2": 1574.8470162647595}
PAPER_78 = {"Cy": 1.5878684004484699e-06, "J": 4.3993261647216775e-05, "La": 0.0575645666156349,
            "R": 9782.098320538586, "Ra": 4.022707268254092, "S": 1.0219611043665433,
            "Ua": 46.652627410857676, "f": 0.00025345499130534544, "g": 9.930472521589149,
            "k": 0.001962423103216288, "rho": 1039.9663798837958}

# (system, parameters, noise seed, (parameter, plant value), onset, input, label, true size)
CASES = [
    ("two_tanks_valve", TANKS_109, 8146887396585710622, ("R1", 56135.655906877), 85.0003235989191,
     1, "component:R1", 4.6135655906877),
    ("paper", PAPER_78, 7843986013281201476, ("Ra", 6.11196812800474), 2.46556336364052, 0,
     "component:Ra", 0.527992032001185),
]


@pytest.mark.parametrize("system, par, seed, comp, onset, profile, label, size", CASES)
def test_a_parameter_fault_sized_over_the_record(system, par, seed, comp, onset, profile, label,
                                                 size, monkeypatch):
    import diagnosis.robust as robust

    calls = []

    def spy(*args, **kw):
        got = record_size(*args, **kw)
        calls.append((args, kw, got))
        return got

    record_size = robust.record_size
    monkeypatch.setattr(robust, "record_size", spy)
    _, r = campaign_run(system, parameters=par, noise_seed=seed, component=comp, onset=onset,
                        input=profile)
    got = {e["candidate"]: e for e in r.estimates}
    e = got[label]
    assert e["source"] == "record fit"
    # the window's fit was off by more than the record's
    assert abs(e["size"] - size) <= 0.01 * size < abs(e["window_size"] - size)
    # its standard error is honest: the truth within 4 of them, and below 10 % of it
    assert abs(e["size"] - size) <= 4 * e["std"] and e["std"] < 0.1 * size
    assert e["uncertainty_bound"] == 0.0 and math.isfinite(e["window_std"])
    args, kw, base = next(c for c in calls if c[0][8] == comp[0])
    # the estimates of one record share its pre-onset fit (tanks: A1's, then R1's):
    # a fresh fit gives the same result to the bit
    import diagnosis.robust_size as robust_size

    robust_size._PRE_FIT[0] = None
    assert record_size(*args, **kw) == base
    # the compiled segments (diagnosis.segment_kernels) give the reference path's fit
    with use_kernels(False):
        ref = record_size(*args, **kw)
    assert base is not None and ref is not None
    assert base[0] == pytest.approx(ref[0], rel=1e-6)
    assert base[1] == pytest.approx(ref[1], rel=1e-4)
    if system == "paper":
        # a record need not start at t = 0: the same fit on the record's times shifted
        shifted = record_size(*args[:1], args[1] + 10.0, *args[2:], **kw)
        assert base is not None and shifted is not None
        assert shifted[0] == pytest.approx(base[0], rel=1e-6)
        assert shifted[1] == pytest.approx(base[1], rel=1e-3)
    # a parameter estimate that does not explain the record keeps its window's size
    for other in got.values():
        if other["kind"] == "parameter" and other["candidate"] != label:
            assert "window_size" not in other
