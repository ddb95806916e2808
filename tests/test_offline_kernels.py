"""The offline driver's per-chunk fast paths give the reference's numbers, bit for bit.

* :func:`diagnosis.offline_kernels.chunk_stats` (the windowed statistic and
  the carried CUSUM in one compiled pass) against
  :func:`diagnosis.offline.windowed`, :meth:`CarriedState.rows`,
  :meth:`~CarriedState.ratio` and :func:`~diagnosis.carried.fold_carried`, on
  random banks' shapes, monitored slots, states and rows (NaN and inf
  included);
* :class:`diagnosis.isolation.RecordNamed` (the parity test's names once per
  record and mode; compiled and numpy) against :func:`~diagnosis.isolation.named`
  of :func:`~diagnosis.isolation.chunk_estimates` on two plants, any segment
  start, chunk and active mode, thresholds low enough that many rows name;
* whole runs of bundled noisy scenarios on four systems through the CLI's
  pipeline: the fast paths against the reference functions, identical
  decisions and residuals.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

pytest.importorskip("numba")

from diagnosis.bank import ObserverBank  # noqa: E402
from diagnosis.carried import CarriedCusum, CarriedState, fold_carried  # noqa: E402
from diagnosis.isolation import RecordNamed, chunk_estimates, named  # noqa: E402
from diagnosis.offline import windowed  # noqa: E402
from diagnosis.offline_kernels import chunk_stats  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def reference_stats(core, r_all, k_seg, k, e):
    """What the driver computes without the kernel (offline.run_rewind's reference lines)."""
    bank = core.bank
    zw = windowed(core, r_all, k_seg, k, e) if core.Nw else None
    Gc = np.zeros((0, 2, bank.n_outputs))
    cs = core.carried
    if cs is not None:
        Rc = bank.to_grid(r_all[k:e])
        Gc = cs.rows(Rc[:, core.a if core.a is not None else 0], core.a, k)
        zw = fold_carried(zw, cs.ratio(Gc), bank.monitored)
    return zw, Gc


def _stub_core(rng, M, m, Nw, carried, a, full):
    monitored = np.ones((M, m), bool) if full else rng.random((M, m)) < 0.7
    monitored.flat[rng.integers(M * m)] = True
    pairs = [(i, j) for i in range(M) for j in range(m) if monitored[i, j]]
    bank = SimpleNamespace(n_modes=M, n_outputs=m, pairs=pairs, monitored=monitored)
    bank.to_grid = lambda r: ObserverBank.to_grid(bank, r)
    Tw = rng.uniform(0.05, 2.0, (M, m))
    Tw[rng.random((M, m)) < 0.15] = np.inf
    settle = rng.integers(0, 30, M)
    cs = None
    if carried:
        on = rng.random((M, m)) < 0.8
        nu = np.where(on, rng.uniform(0.1, 2.0, (M, m)), 0.0)
        bound = rng.uniform(0.5, 20.0, m)
        bound[rng.random(m) < 0.2] = np.inf
        test = CarriedCusum(rng.normal(0, 0.1, (M, m)), rng.uniform(0.05, 1.0, (M, m)), on, bound,
                            nu, int(rng.integers(0, 60)))
        cs = CarriedState(test, 20)
        cs.g = np.abs(rng.normal(0, 2.0, (2, m))) * (rng.random((2, m)) < 0.7)
    core = SimpleNamespace(bank=bank, M=M, m=m, Nw=Nw, Tw=Tw if Nw else None, carried=cs, a=a,
                           start_settle=int(rng.integers(0, 40)))
    core.window_start = lambda: max(Nw - 1, int(settle[a] if a is not None else settle.max()))
    return core


def _chunk(rng, core, N):
    """A chunk ``k_seg <= k < e <= N``; the start margins often inside it."""
    k_seg = int(rng.integers(0, N))
    k = int(rng.integers(k_seg, N))
    e = int(rng.integers(k + 1, N + 1))
    if rng.random() < 0.5:
        core.start_settle = int(rng.integers(k, e))
    if core.carried is not None and rng.random() < 0.5:
        core.carried.test.start = int(rng.integers(k, e + 1))
    return k_seg, k, e


def _same(a, b):
    if a is None or b is None:
        assert a is None and b is None
        return
    assert a.shape == b.shape
    np.testing.assert_array_equal(a, b)            # NaN where NaN, every number bitwise
    assert np.array_equal(np.signbit(a), np.signbit(b))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), M=st.integers(1, 4), m=st.integers(1, 3),
       Nw=st.sampled_from([0, 1, 5, 40]), carried=st.booleans(), full=st.booleans(),
       act=st.integers(-1, 3))
def test_chunk_stats_equal_the_reference(seed, M, m, Nw, carried, full, act):
    rng = np.random.default_rng(seed)
    a = None if act < 0 else act % M
    core = _stub_core(rng, M, m, Nw, carried, a, full)
    N = int(rng.integers(1, 400))
    r_all = rng.normal(0, 1.0, (N, len(core.bank.pairs))) * rng.choice([0.01, 1.0, 100.0])
    if rng.random() < 0.3:
        r_all.flat[rng.integers(r_all.size, size=3)] = rng.choice([np.nan, np.inf, -np.inf, -0.0])
    k_seg, k, e = _chunk(rng, core, N)
    with np.errstate(invalid="ignore", over="ignore"):     # inf rows: NaN in both
        zr, Gr = reference_stats(core, r_all, k_seg, k, e)
    zk, Gk = chunk_stats(core, np.ascontiguousarray(r_all), k_seg, k, e)
    _same(zr, zk)
    _same(Gr, Gk)


# -- the parity test's names ---------------------------------------------------------------
def _parity_case(plant, seed, blind):
    from test_diagnosis_isolation import parity_case

    bank, test, _, w, f = parity_case(plant, seed)
    N = w.shape[0]
    rng = np.random.default_rng(seed)
    # thresholds low enough that many windows name, in both modes; a sensor
    # one mode is blind to (its estimate left as it is: no candidate there)
    test.thresholds = test.thresholds * rng.uniform(0.1, 0.6, test.thresholds.shape)
    if blind:
        i = int(rng.integers(test.energy.shape[0]))
        test.energy = test.energy.copy()
        test.noise_energy = test.noise_energy.copy()
        test.energy[i, f], test.noise_energy[i, f] = 0.0, np.inf
    quiet = np.ones(N, bool)
    quiet[int(rng.integers(0, N - 20)):][:int(rng.integers(1, 30))] = False
    return bank, test, w, quiet


@pytest.mark.parametrize("plant", ["tanks", "starter"])
@pytest.mark.parametrize("seed,blind", [(2, False), (5, True)])
def test_record_named_equals_named_of_the_chunk_estimates(plant, seed, blind):
    bank, test, w, quiet = _parity_case(plant, seed, blind)
    N, M = w.shape[0], test.energy.shape[0]
    rng = np.random.default_rng(seed + 7)
    memo: dict = {}
    fast = {kern: RecordNamed(test, w, bank.n_inputs, quiet, {}, kernel=kern)
            for kern in (True, False)}
    plain = RecordNamed(test, w, bank.n_inputs, None, {}, kernel=True)
    named_rows = 0
    for _ in range(80):
        k_seg = int(rng.integers(0, N - 1))
        k = int(rng.integers(k_seg, N - 1))
        e = int(rng.integers(k + 1, min(N, k + 600) + 1))
        a = int(rng.integers(M))
        ref = named(test, chunk_estimates(test, w, k_seg, k, e, bank.n_inputs, quiet,
                                          active=a, memo=memo), a, np.zeros(test.energy.shape[1], bool))
        for rn in fast.values():
            np.testing.assert_array_equal(rn.rows(k_seg, k, e, a), ref)
        ref0 = named(test, chunk_estimates(test, w, k_seg, k, e, bank.n_inputs, None,
                                           active=a, memo=memo), a, np.zeros(test.energy.shape[1], bool))
        np.testing.assert_array_equal(plain.rows(k_seg, k, e, a), ref0)
        named_rows += int(ref.any(axis=1).sum())
    assert named_rows > 50                  # the names were exercised, not only the quiet rows


# -- whole runs ----------------------------------------------------------------------------
@pytest.mark.parametrize("name,t_end", [("buck_noise", 1.5e-3), ("paper_noise", None),
                                        ("two_tanks_noise", None), ("starter_noise", None)])
def test_bundled_noisy_runs_decide_as_the_reference(monkeypatch, name, t_end):
    """The pipeline (learning runs included) with the fast paths and with the reference
    functions: identical decisions and residuals, bit for bit."""
    import diagnosis
    import diagnosis.offline as offline
    import diagnosis.offline_kernels as ok
    from bondgraph.scenario import load_scenario

    sc = load_scenario(ROOT / "models" / "scenarios" / f"{name}.yaml")
    if t_end is not None:
        sc = dataclasses.replace(sc, t_end=t_end)
    calls = []
    fast_stats = ok.chunk_stats

    def counted(*args):
        calls.append(1)
        return fast_stats(*args)

    monkeypatch.setattr(ok, "chunk_stats", counted)
    fast = diagnosis.diagnose_scenario(sc).result
    monkeypatch.setattr(ok, "chunk_stats", reference_stats)
    monkeypatch.setattr(offline, "RECORD_ONCE", False)
    ref = diagnosis.diagnose_scenario(sc).result
    assert calls
    assert fast.mode_estimate == ref.mode_estimate
    assert np.array_equal(fast.alarms, ref.alarms)
    assert fast.isolated == ref.isolated
    assert fast.switches == ref.switches
    assert fast.discrete_faults == ref.discrete_faults
    assert np.array_equal(np.asarray(fast.residuals), np.asarray(ref.residuals), equal_nan=True)


def test_record_increments_equal_the_increments_of_the_slice():
    """Any slice, within a block or across blocks, empty included; NaN rows count 0."""
    from diagnosis.contradiction import RecordIncrements, increments

    rng = np.random.default_rng(0)
    z = rng.normal(size=(3 * RecordIncrements.BLOCK + 17, 3, 2))
    z[rng.integers(z.shape[0], size=20)] = np.nan
    scale = rng.uniform(0.5, 2.0, (3, 2))
    rec = RecordIncrements(z, scale)
    for _ in range(200):
        k0 = int(rng.integers(0, z.shape[0]))
        k1 = int(rng.integers(k0, min(z.shape[0], k0 + 2 * RecordIncrements.BLOCK) + 1))
        a, b = (int(v) for v in rng.choice(3, 2, replace=False))
        np.testing.assert_array_equal(rec(a, b, k0, k1),
                                      increments(z[k0:k1], a, b, np.ones(2, bool), scale))
