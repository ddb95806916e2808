"""The windowed test's thresholds from a false-alarm rate (``rule="rate"``,
diagnosis.thresholds.rate_bound), not from one learning run's maximum.

A moving mean of residuals over a window about as long as a stay holds about
one independent value per stay: ``1.5 x`` the maximum of one fault-free run
is exceeded by the next run often (buck converter, seeds 0-19: a v alarm on
6 of 20 fault-free runs). The rate rule fits the signed statistic's normal
law on every learnt sample and bounds the probability that a run of the same
length exceeds it anywhere (Bonferroni over samples x outputs).
"""
from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest
from _diag_systems import SCEN
from scipy.signal import lfilter

from bondgraph.scenario import load_scenario
from diagnosis import diagnose_scenario, thresholds_from_data
from diagnosis.thresholds import ThresholdError, rate_bound


def _moving_means(rng, runs: int, n: int, m: int, window: int) -> np.ndarray:
    """``runs`` records ``(n, 1, m)`` of moving means of low-passed white noise
    (a correlated, near-normal statistic as the windowed test's)."""
    e = rng.standard_normal((runs, n + window, m))
    x = lfilter([0.2], [1.0, -0.8], e, axis=1)
    c = np.cumsum(x, axis=1)
    return ((c[:, window:] - c[:, :-window]) / window)[:, :, None, :]


def test_rate_rule_holds_its_false_alarm_rate_where_the_max_rule_does_not():
    rng = np.random.default_rng(0)
    n, m, w = 600, 2, 60          # ~10 independent values per record
    learn = _moving_means(rng, 40, n, m, w)
    fresh = _moving_means(rng, 40, n, m, w)
    over = {"max": 0, "rate": 0}
    for L, F in zip(learn, fresh):
        for rule in over:
            T = thresholds_from_data(L, rule=rule)[0]
            over[rule] += bool((np.abs(F[:, 0]) > T).any())
    # rate 0.01 per run: ~0.4 of 40 expected (Bonferroni: fewer)
    assert over["rate"] <= 2
    assert over["max"] >= 4 * max(over["rate"], 1)


def test_rate_rule_is_never_below_the_max_rule():
    rng = np.random.default_rng(1)
    R = _moving_means(rng, 1, 300, 3, 20)[0]
    assert np.all(thresholds_from_data(R, rule="rate") >= thresholds_from_data(R) - 1e-15)
    # a statistic without spread: the bound is |mean| = max: the max rule
    D = np.full((50, 2, 2), -0.3)
    assert np.array_equal(thresholds_from_data(D, rule="rate"), thresholds_from_data(D))
    # the bound: |mean| + z std, z the normal quantile of 1 - rate / (2 tests)
    x = np.array([[1.0], [-1.0], [1.0], [-1.0]])
    from scipy.stats import norm

    assert rate_bound(x, tests=50, rate=0.01)[0] == pytest.approx(norm.isf(1e-4))
    with pytest.raises(ThresholdError):
        thresholds_from_data(R, rule="rate", rate=1.5)


def _run(name: str, seed: int, t_end: float):
    sc = load_scenario(SCEN / f"{name}.yaml")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return diagnose_scenario(dataclasses.replace(sc, seed=seed, t_end=t_end))


@pytest.mark.parametrize("name, seed, t_end", [
    # with 1.5 x the learning run's maximum: v declared faulty at 0.911 ms
    ("buck_noise", 6, 2.0e-3),
    ("two_tanks_noise", 6, 60.0),
])
def test_fault_free_run_raises_no_windowed_alarm(name, seed, t_end):
    run = _run(name, seed, t_end)
    assert run.result.isolated == []
    assert run.result.mode_accuracy(run.trajectory.flow_mode) >= 0.99
    Tw = np.asarray(run.info["window_thresholds"])
    assert np.all(Tw > 0)
    # in noise the carried CUSUM (diagnosis.carried) runs too, and stays quiet
    assert "carried" in run.info
