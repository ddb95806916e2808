"""The learnt gate of the triggered switch tests (diagnosis.pipeline.stay_bounds, ``test_bound``).

The rewind method runs no switch test that its trigger fires (unless the automaton's
guard holds) where the cost of staying in the active mode over the test's window is no
larger than on fault-free data. That window reaches back to the last switch or ``H``
samples, so the bound is learnt on the same windows: a mode whose stays are shorter
than ``H`` (a PWM converter) gets one too, and measurement noise no longer fires a test
every few samples.

References: the definition written out as a loop; the full-window maximum
(``windowed_means``) where every stay is longer than the window; on two noisy
switched plants (buck converter, two tanks), the same decisions as without the bound.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from bondgraph.scenario import load_scenario
from diagnosis.pipeline import stay_bounds, windowed_means

ROOT = Path(__file__).resolve().parents[1]


def _loop(R, T, modes, names, H, resets, use):
    N = R.shape[0]
    out = np.zeros(len(names))
    for i, name in enumerate(names):
        z2 = np.nansum((R[:, i, :] / T[i]) ** 2, axis=1)
        for k in range(N):
            if modes[k] != name or not use[k]:
                continue
            last = max([0] + [r for r in resets if r <= k])
            s = max(k - H, last)
            out[i] = max(out[i], float(z2[s:k + 1].sum()))
    return out


@pytest.mark.parametrize("seed", range(6))
def test_stay_bounds_equal_the_loop(seed):
    rng = np.random.default_rng(seed)
    N, M, m = 300, 2, 2
    names = ["a", "b"]
    lens = rng.integers(3, 60, size=40)
    modes = np.array([names[i % 2] for i, L in enumerate(lens) for _ in range(L)][:N])
    resets = np.flatnonzero(modes[1:] != modes[:-1]) + 1
    R = rng.normal(size=(N, M, m))
    R[rng.random(R.shape) < 0.05] = np.nan           # unmonitored slots, missing samples
    T = rng.uniform(0.5, 2.0, size=(M, m))
    use = rng.random(N) < 0.9
    H = int(rng.integers(2, 40))
    got = stay_bounds(R, T, modes, names, H, resets, use)
    assert np.allclose(got, _loop(R, T, modes, names, H, resets, use), rtol=1e-12, atol=1e-12)


def test_long_stays_give_the_full_window_maximum():
    # every stay longer than H + 1 samples: the bound is the largest cost over H + 1
    # consecutive samples of the mode (every shorter window lies inside one of them)
    rng = np.random.default_rng(3)
    names = ["a", "b"]
    modes = np.array([names[i % 2] for i in range(6) for _ in range(80)])
    resets = np.flatnonzero(modes[1:] != modes[:-1]) + 1
    R = rng.normal(size=(modes.size, 2, 3))
    T = rng.uniform(0.5, 2.0, size=(2, 3))
    H = 30
    use = np.ones(modes.size, dtype=bool)
    got = stay_bounds(R, T, modes, names, H, resets, use)
    for i, name in enumerate(names):
        z2 = np.nansum((R[:, i, :] / T[i]) ** 2, axis=1)[:, None]
        cs = windowed_means(z2, H + 1, resets)[:, 0] * (H + 1)
        sel = (modes == name) & np.isfinite(cs)
        assert got[i] == pytest.approx(float(cs[sel].max()), rel=1e-12)


@pytest.mark.parametrize("name,t_end", [("buck_noise", 1.2e-3), ("two_tanks_noise", None)])
def test_noisy_runs_test_rarely_and_decide_the_same(monkeypatch, name, t_end):
    """Fault-free noisy records of two plants whose stays are shorter than the switch
    search's window in some mode: the learnt gate is positive there (where the
    full-window ``stay_bound`` is 0), and the run with it decides exactly as the run
    without it while running a fraction of the switch tests."""
    import diagnosis
    import diagnosis.offline as offline
    from diagnosis.switch_test import SwitchTest

    orig = offline.run_rewind
    got = []
    monkeypatch.setattr(offline, "run_rewind",
                        lambda *a, **k: got.append((a, k)) or orig(*a, **k))
    sc = load_scenario(ROOT / "models" / "scenarios" / f"{name}.yaml")
    if t_end is not None:
        sc = dataclasses.replace(sc, t_end=t_end)
    diagnosis.diagnose_scenario(sc)
    args, kwargs = got[-1]
    opts = kwargs["options"]
    assert np.all(np.asarray(opts.test_bound) > 0)
    # (to the rounding of the two sums: a cumulative sum over the record, a moving one)
    assert np.all(np.asarray(opts.test_bound) >= np.asarray(opts.stay_bound) * (1 - 1e-9))
    assert not np.all(np.asarray(opts.stay_bound) > 0)

    calls = []
    real = SwitchTest.__call__
    monkeypatch.setattr(SwitchTest, "__call__", lambda self, *a, **k: calls.append(1)
                        or real(self, *a, **k))
    runs = {}
    for tag, tb in (("learnt", opts.test_bound), ("none", None)):
        calls.clear()
        res = orig(*args, **{**kwargs, "options": dataclasses.replace(opts, test_bound=tb)})
        runs[tag] = (res, len(calls))
    (a, na), (b, nb) = runs["learnt"], runs["none"]
    assert len(a.switches) >= 3
    assert a.switches == b.switches and a.isolated == b.isolated
    assert [str(d) for d in a.discrete_faults] == [str(d) for d in b.discrete_faults]
    assert list(a.mode_estimate) == list(b.mode_estimate)
    assert np.array_equal(a.alarms, b.alarms)
    # the switch tests that noise fired, and that decide nothing, are gone
    assert na - len(a.switches) < 0.25 * (nb - len(b.switches))
    # the fast path's skip of gated rows is exact: the straightforward path (every
    # triggered test run, each by rerunning the observers) decides the same
    ref = orig(*args, **kwargs, reference=True)
    assert ref.switches == a.switches and ref.isolated == a.isolated
    assert list(ref.mode_estimate) == list(a.mode_estimate)
    assert np.array_equal(ref.alarms, a.alarms)
