"""The parity bias test and its isolation rule (diagnosis.isolation), on synthetic data.

Two small plants of tests/_diag_plants.py (the two tanks: a pure integrator
in one mode, whose bias every observer absorbs; the starter: 3 modes, 4
outputs, C mode-dependent, D != 0), simulated exactly, with noise.
"""
import numpy as np
import pytest

from diagnosis import ObserverBank
from diagnosis.isolation import (ParityTest, chunk_estimates, isolate_rows, named,
                                 parity_from_run)
from diagnosis.options import Options

from _diag_plants import simulate, smooth_input, starter, tanks


# -- the rule on synthetic bias estimates -----------------------------------------
def _rule(b, energy=(4.0, 4.0, 4.0), T=(1.0, 1.0, 1.0), nu=(1.0, 1.0, 1.0), excluded=None):
    return isolate_rows(np.atleast_2d(np.asarray(b, float)), np.asarray(energy, float),
                        np.asarray(T, float), np.asarray(nu, float), excluded)


def test_named_above_threshold_not_below():
    assert _rule([0.0, 1.1, 0.1]).tolist() == [[False, True, False]]
    assert _rule([0.0, 0.9, 0.1]).tolist() == [[False, False, False]]
    assert _rule([0.0, -1.1, 0.1]).tolist() == [[False, True, False]]     # either sign
    # per-sensor thresholds (output units)
    assert _rule([1.1, 0.0, 0.0], T=(2.0, 1.0, 1.0)).tolist() == [[False, False, False]]


def test_the_best_direction_is_named_alone_with_a_margin():
    # both pass; sensor 0 explains 4 * 3^2 = 36, sensor 2 explains 4 * 1.2^2 = 5.8:
    # more than the noise energy (1) apart -> sensor 0 alone
    assert _rule([3.0, 0.0, 1.2]).tolist() == [[True, False, False]]


def test_directions_the_model_cannot_tell_apart_are_named_as_a_group():
    # both pass and explain the window within the noise energy of each other
    out = _rule([1.5, 1.45, 0.0])
    assert out.tolist() == [[True, True, False]]
    # a larger noise energy on the second makes a wider group; a smaller one splits it
    assert _rule([2.0, 1.8, 0.0], nu=(1.0, 0.5, 1.0)).tolist() == [[True, False, False]]
    assert _rule([2.0, 1.8, 0.0], nu=(1.0, 4.0, 1.0)).tolist() == [[True, True, False]]


def test_excluded_blind_and_nan_rows_name_nobody():
    assert _rule([1.5, 0.0, 0.0], excluded=np.array([True, False, False])).tolist() == \
        [[False, False, False]]
    assert _rule([1.5, 0.0, 0.0], energy=(0.0, 4.0, 4.0)).tolist() == [[False, False, False]]
    assert _rule([np.nan] * 3).tolist() == [[False, False, False]]
    # odd and even numbers of outputs, several rows at once
    out = _rule([[0.0, 1.1], [1.1, 0.0], [0.2, 0.3]], energy=(1.0, 1.0), T=(1.0, 1.0),
                nu=(0.5, 0.5))
    assert out.tolist() == [[False, True], [True, False], [False, False]]


def test_no_other_mode_may_explain_the_jump():
    T = np.ones((2, 2))
    test = ParityTest(np.zeros((2, 4, 2, 2)), np.zeros((2, 4, 1, 2)), np.ones((2, 2)), 2, 0.1,
                      thresholds=T, noise_energy=0.5 * T)
    zb = np.array([[[1.5, 0.0], [1.5, 0.0]],        # both modes see the jump on sensor 0
                   [[1.5, 0.0], [0.2, 0.0]]])       # mode 1 explains the window
    assert named(test, zb, 0, np.zeros(2, bool)).tolist() == [[True, False], [False, False]]


# -- the test on two plants ------------------------------------------------------------
PLANTS = {
    # plant, dt, the mode of the biased stretch, the biased output, its noise
    # sigma, the input's scale (the thresholds' floor is a fraction of the
    # outputs' range: an integrating level must not drift over many metres)
    "tanks": (tanks(), 0.05, "closed", 0, 0.01, 0.01),
    "starter": (starter(), 2e-4, "run", 2, 0.02, 1.0),
}


def _data(models, dt, mode, N, sigma, seed, bias=None, scale=1.0):
    p = next(iter(models.values()))[1].shape[1]
    t, u = smooth_input(N, p, dt, seed=seed, scale=scale)
    y, _ = simulate(models, [mode] * N, t, u, np.zeros(next(iter(models.values()))[0].shape[0]))
    rng = np.random.default_rng(seed + 100)
    y = y + sigma * rng.standard_normal(y.shape)
    if bias is not None:
        f, k0, b = bias
        y[k0:, f] += b
    return t, u, y


@pytest.mark.parametrize("plant", sorted(PLANTS))
def test_a_five_sigma_bias_is_named_alone_and_in_time(plant):
    models, dt, mode, f, s, sc = PLANTS[plant]
    m = next(iter(models.values()))[2].shape[0]
    sigma = np.full(m, s)
    bank = ObserverBank(models, [-4.0 / (10 * dt), -5.0 / (10 * dt)], dt=dt, noise=sigma)
    half = 6
    N = 3000
    t, u, y = _data(models, dt, mode, N, s, seed=1, scale=sc)
    test = parity_from_run(bank, dt, half, u, y, [mode] * N)
    assert test is not None and np.isfinite(test.thresholds).all()
    a = bank.mode_names.index(mode)
    k0 = 1500
    none = np.zeros(m, bool)
    # a fault-free record of another seed: nobody is named
    _, u2, y2 = _data(models, dt, mode, N, s, seed=2, scale=sc)
    zb = chunk_estimates(test, np.hstack([u2, y2]), 0, 0, N, bank.n_inputs)
    assert not named(test, zb, a, none).any()
    # 5 sigma on output f from k0: named within the window, alone
    _, u3, y3 = _data(models, dt, mode, N, s, seed=2, bias=(f, k0, 5 * s), scale=sc)
    zb = chunk_estimates(test, np.hstack([u3, y3]), 0, 0, N, bank.n_inputs)
    out = named(test, zb, a, none)
    rows = np.flatnonzero(out.any(axis=1))
    assert rows.size and k0 <= rows[0] <= k0 + 2 * half
    assert set(np.flatnonzero(out.any(axis=0))) == {f}


def test_a_window_reaching_before_a_reset_or_into_a_guard_band_is_not_evaluated():
    models, dt, mode, f, s, sc = PLANTS["tanks"]
    bank = ObserverBank(models, [-8.0, -10.0], dt=dt, noise=[s] * 3)
    test = ParityTest.of_bank(bank, dt, 4, [s] * 3)
    w = np.random.default_rng(0).standard_normal((50, 4))
    zb = chunk_estimates(test, w, 20, 10, 50, 1)
    assert np.isnan(zb[:17]).all() and np.isfinite(zb[17:]).all()      # first full window at 27
    quiet = np.ones(50, bool)
    quiet[35] = False
    zb = chunk_estimates(test, w, 0, 0, 50, 1, quiet)
    assert np.isnan(zb[35:43]).all() and np.isfinite(zb[43:]).all()


def test_the_rewind_names_the_absorbed_bias_and_the_stream_agrees():
    """The tanks' closed mode: tank 1 integrates, so every observer absorbs a level
    bias; the residual rules miss it, the parity test names it (offline = stream).
    8 sigma: this is the wiring through the decision side on a short record; the
    test's power at 5 sigma is checked above."""
    models, dt, mode, f, s, sc = PLANTS["tanks"]
    sigma = [s, s, s]
    bank = ObserverBank(models, [-4.0, -5.0], dt=dt, noise=sigma)
    N = 700
    t, u, y = _data(models, dt, mode, N, s, seed=1, scale=sc)
    T = np.abs(bank.residuals(t, u, y)).max(axis=0) * 1.5
    T = np.where(T > 0, T, 1.0)
    test = parity_from_run(bank, dt, 15, u, y, [mode] * N)
    _, u3, y3 = _data(models, dt, mode, N, s, seed=2, bias=(f, 450, 8 * s), scale=sc)
    plain = bank.run(t, u3, y3, T, mode0=mode)
    assert plain.isolated_outputs == []           # absorbed: the residuals miss it
    opts = Options().with_parity(test)
    off = bank.run(t, u3, y3, T, mode0=mode, options=opts)
    assert [n for _, n in off.isolated] == [bank.output_names[f]]
    assert 450 * dt <= off.isolated[0][0] <= (450 + 2 * 15 + 3) * dt
    st = bank.stream(dt, T, mode0=mode, options=opts)
    for k in range(N):
        st.step(u3[k], y3[k])
    on = st.result()
    assert [n for _, n in on.isolated] == [n for _, n in off.isolated]
    np.testing.assert_allclose([x for x, _ in on.isolated], [x for x, _ in off.isolated])


@pytest.mark.parametrize("hold", ["zoh", "foh"])
def test_window_matrices_are_the_sampled_response(hold):
    """``O x0 + T_u U`` is the exact sampled output (a 3-state, 2-input, 2-output plant, D != 0)."""
    from diagnosis.discretize import discretize
    from diagnosis.isolation import _window_matrices

    rng = np.random.default_rng(0)
    A = rng.standard_normal((3, 3)) - 2 * np.eye(3)
    B, C, D = rng.standard_normal((3, 2)), rng.standard_normal((2, 3)), rng.standard_normal((2, 2))
    N, dt = 7, 0.1
    O, Tu = _window_matrices(A, B, C, D, dt, N, hold)
    Phi, Ga, Gb = discretize(A, B, dt, hold)
    x0, u = rng.standard_normal(3), rng.standard_normal((N, 2))
    x, Y = x0.copy(), []
    for k in range(N):
        if k:
            x = Phi @ x + Ga @ u[k - 1] + Gb @ u[k]
        Y.append(C @ x + D @ u[k])
    np.testing.assert_allclose(O @ x0 + Tu @ u.reshape(-1), np.concatenate(Y), atol=1e-12)


# -- the whole-record estimates (speed: one correlation per mode and record) -----------
@pytest.mark.parametrize("M, N, m, p, L", [(2, 40, 3, 1, 1000), (1, 8, 2, 2, 20000),
                                           (2, 6, 1, 0, 30), (3, 12, 2, 1, 47)])
def test_record_estimates_equal_the_windowed_estimates(M, N, m, p, L):
    """Overlap-save FFT blocks (one block, several blocks, the short-record path)
    give every window's estimate of the direct windowed sum."""
    rng = np.random.default_rng(N + L)
    test = ParityTest(rng.standard_normal((M, N, m, m)), rng.standard_normal((M, N, p, m)),
                      np.ones((M, m)), N // 2, 0.1)
    w = rng.standard_normal((L, p + m))
    from numpy.lib.stride_tricks import sliding_window_view
    W = sliding_window_view(w, N, axis=0)                        # (L - N + 1, q, N)
    for i in range(M):
        ref = (np.einsum("lcs,scf->lf", W[:, p:], test.wy[i])
               + np.einsum("lcs,scf->lf", W[:, :p], test.wu[i]))
        got = test.record_estimates(w, i, p)
        assert got.shape == ref.shape
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12 * np.abs(ref).max())


def parity_case(plant, bias_seed, N=1500):
    """A plant's bank, its parity test learnt on a fault-free run (seed 1), that
    run ``(t, u, y)``, a record ``w = [u | y]`` with a bias of 6 noise sigmas on
    the plant's sensor ``f`` from sample 900 (noise seed ``bias_seed``), and ``f``."""
    models, dt, mode, f, s, sc = PLANTS[plant]
    m = next(iter(models.values()))[2].shape[0]
    bank = ObserverBank(models, [-4.0 / (10 * dt), -5.0 / (10 * dt)], dt=dt, noise=[s] * m)
    t, u, y = _data(models, dt, mode, N, s, seed=1, scale=sc)
    test = parity_from_run(bank, dt, 10, u, y, [mode] * N)
    _, u3, y3 = _data(models, dt, mode, N, s, seed=bias_seed, bias=(f, 900, 6 * s), scale=sc)
    return bank, test, (t, u, y), np.hstack([u3, y3]), f


@pytest.mark.parametrize("plant", sorted(PLANTS))
def test_the_memo_gives_the_per_chunk_estimates_and_decisions(plant, monkeypatch):
    """chunk_estimates with a record's memo = without it (to rounding, same NaN rows,
    any segment start and active mode), and the rewind decides the same either way."""
    import diagnosis.isolation as iso

    bank, test, (t, u, y), w, _ = parity_case(plant, 2)
    N, mode = w.shape[0], PLANTS[plant][2]
    u3, y3 = w[:, :bank.n_inputs], w[:, bank.n_inputs:]
    quiet = np.ones(N, bool)
    quiet[300:310] = False
    memo: dict = {}
    for k_seg, k, e, active in [(0, 0, N, None), (100, 120, 700, 0), (0, 800, 1200, 1),
                                (850, 860, N, 0)]:
        a = chunk_estimates(test, w, k_seg, k, e, bank.n_inputs, quiet, active=active)
        b = chunk_estimates(test, w, k_seg, k, e, bank.n_inputs, quiet, active=active, memo=memo)
        np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
        np.testing.assert_allclose(b, a, rtol=1e-9, atol=1e-12 * np.nanmax(np.abs(a)))
    T = np.abs(bank.residuals(t, u, y)).max(axis=0) * 1.5
    T = np.where(T > 0, T, 1.0)
    opts = Options().with_parity(test)
    out = {}
    for whole in (True, False):
        monkeypatch.setattr(iso, "WHOLE_RECORD", whole)
        out[whole] = bank.run(t, u3, y3, T, mode0=mode, options=opts)
    assert out[True].isolated == out[False].isolated and out[True].isolated
    assert out[True].mode_estimate == out[False].mode_estimate
    np.testing.assert_array_equal(out[True].alarms, out[False].alarms)
