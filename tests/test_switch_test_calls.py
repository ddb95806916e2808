"""The per-test Python of the rewind method's switch test: less of it, the same decisions.

In noise the switch test runs hundreds of times per record (a PWM converter:
~1 500 tests in 10^5 samples) and its Python around the compiled sums costs
as much as the sums. Checked here: the carried CUSUM's flagged outputs
computed in lists equal the numpy rule (NaN and inf included); the offline
driver asks whether kernels are enabled once per record, not at every test;
the no-guard arrays that the tests without a guard share are never written
by the compiled test, on the noisy records of two plants.
"""
from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import diagnosis.offline as offline
import diagnosis.straddle_kernels as sk
from bondgraph import compiled
from bondgraph.scenario import load_scenario
from diagnosis import diagnose_scenario
from diagnosis.rewind import RewindCore
from _diag_systems import SCEN

_VAL = st.sampled_from([0.0, 0.5, 1.0, 1.0 + 1e-12, 2.0, -1.0, np.inf, -np.inf, np.nan])


@settings(max_examples=200, deadline=None)
@given(m=st.integers(1, 5), M=st.integers(1, 3), data=st.data())
def test_switch_healthy_equals_the_numpy_rule(m, M, data):
    g = np.array(data.draw(st.lists(_VAL, min_size=2 * m, max_size=2 * m)), float).reshape(2, m)
    bound = np.array(data.draw(st.lists(st.sampled_from([1.0, 0.5, np.inf]), min_size=m,
                                        max_size=m)), float)
    healthy = np.array(data.draw(st.lists(st.booleans(), min_size=M * m, max_size=M * m)),
                       bool).reshape(M, m)
    fake = SimpleNamespace(carried=SimpleNamespace(g=g, test=SimpleNamespace(bound=bound)))
    got = RewindCore._switch_healthy(fake, healthy)
    flagged = g.max(axis=0) > bound              # the rule: NaN in either row flags nothing
    want = healthy & ~flagged[None, :]
    assert got.dtype == bool and got.shape == healthy.shape
    assert np.array_equal(got, want)


@pytest.mark.skipif(not compiled.enabled(), reason="the compiled switch test needs numba")
@pytest.mark.parametrize("name, scale", [("buck_noise", 1.0), ("two_tanks_noise", 2.0)])
def test_one_kernel_question_per_record_and_shared_arrays_untouched(name, scale, monkeypatch):
    sc = load_scenario(SCEN / f"{name}.yaml")
    sc = dataclasses.replace(sc, t_end=sc.t_end * scale)
    asked = []
    real = compiled.enabled

    def counted():
        asked.append(1)
        return real()

    monkeypatch.setattr(compiled, "enabled", counted)
    tests = []
    orig_test = RewindCore._hypothesis

    def hyp(self, *a, **k):
        tests.append(1)
        return orig_test(self, *a, **k)

    monkeypatch.setattr(RewindCore, "_hypothesis", hyp)
    calls = []
    orig_run = offline.run_rewind

    def run(*a, **k):
        n0, t0 = len(asked), len(tests)
        out = orig_run(*a, **k)
        calls.append((len(asked) - n0, len(tests) - t0))
        return out

    monkeypatch.setattr(offline, "run_rewind", run)
    sk._NO_GUARD.clear()
    res = diagnose_scenario(sc).result
    assert res.switches, "a switched record"
    total_tests = sum(t for _, t in calls)
    assert total_tests > 20
    for n_asked, n_tests in calls:
        # once when the driver starts, and not once per test (a few per
        # record elsewhere: the hand-over, the guards' check at a switch)
        assert n_asked <= 4 + len(res.switches) or n_asked < n_tests / 4
    assert sum(a for a, _ in calls) < total_tests
    # tests without a guard holding ran on the shared arrays: still all clear
    assert sk._NO_GUARD, "no test ran without a guard holding"
    for gin, gsc in sk._NO_GUARD.values():
        assert not gin.any() and (gsc == -1).all()
