"""The carried CUSUM of each output's residual mean (diagnosis.carried).

Unit checks of the recursion, the rewind and the tail bound on synthetic
data; on two plants (the buck converter: stays shorter than the windowed
test's window plus its settling, whose v bias the restarted window misses;
the two tanks: an h2 bias absorbed while the valve is closed, offline =
stream) the learnt test names the biased sensor in time.
"""
import dataclasses
import warnings

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as hs

from bondgraph.scenario import load_scenario
from diagnosis import diagnose_scenario
from diagnosis.carried import (CarriedCusum, CarriedState, cusum_rows, learn_carried,
                               tail_bound)
from _diag_systems import SCEN


def _page(x, g0, nu):
    g = np.array(g0, float)
    out = []
    for row, n in zip(x, np.broadcast_to(nu, x.shape)):
        g = np.maximum(0.0, g + np.stack([row - n, -row - n]))
        out.append(g.copy())
    return np.array(out)


def test_cusum_rows_is_pages_recursion_from_any_state():
    rng = np.random.default_rng(0)
    x = rng.standard_normal((200, 3)) + np.array([0.0, 0.8, -1.5])
    g0 = np.abs(rng.standard_normal((2, 3))) * 3
    nu = rng.uniform(0.2, 1.0, (200, 3))
    np.testing.assert_allclose(cusum_rows(x, g0, nu), _page(x, g0, nu), atol=1e-12)
    # in pieces from the carried state: the same rows
    G1 = cusum_rows(x[:70], g0, nu[:70])
    G2 = cusum_rows(x[70:], G1[-1], nu[70:])
    np.testing.assert_allclose(np.vstack([G1, G2]), _page(x, g0, nu), atol=1e-12)


def _test(m=2, M=1):
    return CarriedCusum(np.zeros((M, m)), np.ones((M, m)), np.ones((M, m), bool),
                        np.full(m, 5.0), np.full((M, m), 0.5))


def test_a_switch_rewinds_the_state_to_its_onset_within_the_history():
    st = CarriedState(_test(), history=10)
    x = np.ones((30, 2)) * np.array([2.0, 0.0])
    G = st.rows(x, 0, 0)
    st.commit(0, G)
    assert st.last == 29 and st.g[0, 0] == pytest.approx(45.0)
    st.rewind(25)                    # rows 25..29 were read in the old mode
    assert st.last == 24 and st.g[0, 0] == pytest.approx(37.5)
    st.rewind(2)                     # older than the history: the oldest kept (row 20)
    assert st.last == 20 and st.g[0, 0] == pytest.approx(31.5)
    st.rewind(40)                    # a later onset: nothing to undo
    assert st.last == 20
    # rows skipped at a rewind hold its state: a later rewind into them reads it
    st.commit(26, st.rows(x[:4], 0, 26))         # samples 21..25 skipped
    assert st.last == 29 and st.g[0, 0] == pytest.approx(31.5 + 6.0)
    st.rewind(24)
    assert st.g[0, 0] == pytest.approx(31.5)
    st.rewind(0)                     # before the start: nothing kept that old
    assert st.last == 20
    # no mode (None) or a slot that is off adds nothing: the sums hold
    t = _test()
    t.on[0, 1] = False
    t.nu[0, 1] = 0.0
    st = CarriedState(t, history=4)
    st.g[:] = 3.0
    assert np.all(st.rows(np.full((5, 2), 9.0), None, 0) == 3.0)
    G = st.rows(np.full((5, 2), 9.0), 0, 0)
    assert np.all(G[:, :, 1] == 3.0) and G[-1, 0, 0] == pytest.approx(3.0 + 5 * 8.5)


class _IndexedRing(CarriedState):
    """CarriedState.commit as it was written with index arrays (the reference)."""

    def commit(self, k0, G):
        L = G.shape[0]
        if L == 0:
            return
        if self.last >= 0 and k0 > self.last + 1:
            gap = np.arange(max(self.last + 1, k0 - self.n), k0)
            self.ring[gap % self.n] = self.g
        self.g = G[-1].copy()
        tail = min(L, self.n)
        ks = np.arange(k0 + L - tail, k0 + L)
        self.ring[ks % self.n] = G[L - tail:]
        self.last = k0 + L - 1
        self.first = max(self.first, self.last - self.n + 1)


@given(hs.integers(1, 12), hs.lists(hs.tuples(hs.integers(0, 6), hs.integers(0, 30),
                                              hs.integers(-1, 40)), max_size=25))
def test_commit_writes_the_ring_as_index_arrays_do(history, steps):
    # commits of 0-30 rows after gaps of 0-6 skipped samples (a rewind's), with
    # rewinds between them, wrapping the ring: the same ring, state and rewinds
    rng = np.random.default_rng(history)
    a, b = CarriedState(_test(), history), _IndexedRing(_test(), history)
    k = 0
    for gap, L, back in steps:
        k += gap if a.last >= 0 else 0
        G = rng.standard_normal((L, 2, 2))
        a.commit(k, G)
        b.commit(k, G)
        assert np.array_equal(a.ring, b.ring) and np.array_equal(a.g, b.g)
        assert (a.last, a.first) == (b.last, b.first)
        if back >= 0:
            a.rewind(back)
            b.rewind(back)
            assert np.array_equal(a.g, b.g) and a.last == b.last
        k = a.last + 1


def test_the_tail_bound_holds_its_rate_on_fresh_runs():
    """iid normal increments, reference 1/2: a bound learnt on one run of 4000
    samples is exceeded by few fresh runs (p = 0.05 each)."""
    rng = np.random.default_rng(3)

    def run():
        return cusum_rows(rng.standard_normal((4000, 1)), np.zeros((2, 1)), 0.5)[:, 0, 0]

    bounds = [tail_bound(run(), 0.05) for _ in range(5)]
    assert all(np.isfinite(bounds))
    over = sum(run().max() > b for b in bounds for _ in range(20))
    assert over <= 12                           # 100 fresh runs, ~5 expected
    assert min(bounds) > np.median([run().max() for _ in range(20)])
    assert np.isnan(tail_bound(np.zeros(50), 0.05))           # no excursion


def test_learnt_bound_is_above_the_learning_runs_own_maximum():
    rng = np.random.default_rng(4)
    N = 3000
    R = rng.standard_normal((N, 2, 2)) * np.array([1.0, 0.1])
    modes = (np.arange(N) // 150) % 2
    shift = np.full((2, 2), 0.3)
    shift[1, 0] = np.inf                        # off in mode 1, output 0
    ct = learn_carried(R, modes, np.ones(N, bool), shift, factor=1.5)
    assert ct is not None and not ct.on[1, 0] and ct.on[0, 0]
    np.testing.assert_allclose(ct.scale, [[1.0, 0.1], [1.0, 0.1]], rtol=0.1)
    ra = R[np.arange(N), modes]
    g = np.zeros((2, 2))
    peak = np.zeros(2)
    for k in range(N):
        x, nu = ct.increments(ra[k:k + 1], int(modes[k]))
        g = cusum_rows(x, g, nu)[-1]
        peak = np.maximum(peak, g.max(axis=0))
    assert np.all(ct.bound >= 1.5 * peak - 1e-9)


def _buck(name, seed, **kw):
    sc = load_scenario(SCEN / f"{name}.yaml")
    diag = {k: v for k, v in (sc.diagnosis or {}).items() if k not in ("poles", "thresholds")}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return diagnose_scenario(dataclasses.replace(sc, seed=seed, diagnosis=diag, **kw))


def _spied(name, seed, **kw):
    """``_buck(name, seed, **kw)`` and the arguments of its diagnosis's ``bank.run``."""
    from diagnosis.bank import ObserverBank

    seen = {}
    run_ = ObserverBank.run

    def spy(self, *a, **k):
        res = run_(self, *a, **k)
        seen.update(args=a, kw=k)               # the last call: the diagnosis itself
        return res

    ObserverBank.run = spy
    try:
        run = _buck(name, seed, **kw)
    finally:
        ObserverBank.run = run_
    return run, seen


def test_buck_v_bias_named_across_switches():
    """buck_bias_v's 5-sigma v bias (seed 1: missed on the old code, its jump
    taken for a switch), on a shortened record (onset at 1.3 ms, 0.55 ms
    after the start margin): named by the carried test within 10 tau.
    (Fault-free buck and two tanks runs: tests/test_diagnosis_rate_thresholds.py.)"""
    sc = load_scenario(SCEN / "buck_bias_v.yaml")
    run = _buck("buck_bias_v", 1, t_end=1.9e-3,
                faults=[dataclasses.replace(sc.faults[0], start=1.3e-3)])
    tau = run.info["time_constant"]
    assert [n for _, n in run.result.isolated] == ["v"]
    assert "carried" in run.info and np.all(np.isfinite(run.info["carried"]["bounds"]))
    assert 1.3e-3 <= run.result.isolated[0][0] <= 1.3e-3 + 10 * tau


def test_two_tanks_h2_bias_named_in_time_offline_and_streaming():
    """two_tanks_bias_h2, seed 0 (20.6 tau late on the old code: the parity
    test needs a full window after the last switch): the carried test names
    h2 within 10 tau; the streaming path reads the same test and decides the
    same."""
    run, seen = _spied("two_tanks_bias_h2", 0)
    tau = run.info["time_constant"]
    assert [n for _, n in run.result.isolated] == ["h2"]
    assert 60.0 <= run.result.isolated[0][0] <= 60.0 + 10 * tau
    t, u, y, T = seen["args"][:4]
    kw = seen["kw"]
    st = run.bank.stream(t[1] - t[0], T, mode0=kw["mode0"], options=kw["options"],
                         x0=kw["x0"])
    for k in range(t.size):
        st.step(u[k], y[k])
    on = st.result()
    assert [n for _, n in on.isolated] == ["h2"]
    np.testing.assert_allclose(on.isolated[0][0], run.result.isolated[0][0])
