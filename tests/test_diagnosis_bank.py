"""The stacked observer bank: exact discretisation, fast evaluations, data checks."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.integrate import solve_ivp

from diagnosis import BankError, ObserverBank
from diagnosis.discretize import discretize
from diagnosis.lti import BlockBank

from _diag_paper import MODELS, POLES, TABLE4


def _random_stable(rng, n, q):
    M = rng.normal(size=(n, n))
    F = M - (np.max(np.linalg.eigvals(M).real) + 0.5 + rng.random()) * np.eye(n)
    return F, rng.normal(size=(n, q))


@pytest.mark.parametrize("hold", ["foh", "zoh"])
def test_discretisation_is_exact_for_its_hold(hold):
    rng = np.random.default_rng(3)
    F, G = _random_stable(rng, 3, 2)
    dt = 0.05
    w = rng.normal(size=(6, 2))
    Phi, Ga, Gb = discretize(F, G, dt, hold)
    x = rng.normal(size=3)
    for k in range(5):
        def wt(s, k=k):
            if hold == "zoh":
                return w[k]
            return w[k] + (w[k + 1] - w[k]) * (s - k * dt) / dt
        sol = solve_ivp(lambda s, x: F @ x + G @ wt(s), (k * dt, (k + 1) * dt), x,
                        rtol=1e-12, atol=1e-13)
        x_ref = sol.y[:, -1]
        x_new = Phi @ x + Ga @ w[k] + Gb @ w[k + 1]
        np.testing.assert_allclose(x_new, x_ref, rtol=1e-9, atol=1e-11)
        x = x_ref


def _bank_from(rng, No, n, q):
    Phi, Ga, Gb, h, j = [], [], [], [], []
    for _ in range(No):
        F, G = _random_stable(rng, n, q)
        P, a, b = discretize(F, G, 0.01, "foh")
        Phi.append(P), Ga.append(a), Gb.append(b)
        h.append(rng.normal(size=n)), j.append(rng.normal(size=q))
    return BlockBank(Phi, Ga, Gb, h, j)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), No=st.integers(1, 5), n=st.integers(1, 5),
       N=st.integers(1, 300))
def test_modal_evaluation_equals_the_direct_recursion(seed, No, n, N):
    rng = np.random.default_rng(seed)
    bb = _bank_from(rng, No, n, 2)
    w = rng.normal(size=(N, 2))
    x0 = rng.normal(size=(No, n))
    r1, x1, xs1 = bb.run(x0, w, return_states=True)
    r2, x2, xs2 = bb.run_direct(x0, w, return_states=True)
    scale = 1 + np.abs(r2).max()
    np.testing.assert_allclose(r1, r2, atol=1e-8 * scale)
    np.testing.assert_allclose(xs1, xs2, atol=1e-8 * (1 + np.abs(xs2).max()))
    np.testing.assert_allclose(x1, x2, atol=1e-8 * (1 + np.abs(x2).max()))


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(1, 4), N=st.integers(1, 400))
def test_schur_evaluation_equals_the_direct_recursion(seed, n, N):
    rng = np.random.default_rng(seed)
    bb = _bank_from(rng, 2, n, 3)
    bb._lifted, bb._modal = [0, 1], []          # force the Schur back-substitution
    w = rng.normal(size=(N, 3))
    x0 = rng.normal(size=(2, n))
    r1, x1 = bb.run(x0, w)
    r2, x2 = bb.run_direct(x0, w)
    np.testing.assert_allclose(r1, r2, atol=1e-9 * (1 + np.abs(r2).max()))
    np.testing.assert_allclose(x1, x2, atol=1e-9 * (1 + np.abs(x2).max()))


def test_jordan_block_uses_the_schur_path():
    F = np.array([[-2.0, 1.0], [0.0, -2.0]])            # defective
    P, a, b = discretize(F, np.eye(2), 0.1, "foh")
    bb = BlockBank([P], [a], [b], [[1.0, 0.0]], [[0.0, 0.0]])
    assert bb._lifted == [0]


def _record(N=3000, dt=1e-3, seed=0):
    """True system of the paper simulated exactly (closed then open at N/2)."""
    from scipy.linalg import expm

    A = [MODELS["closed"][0], MODELS["open"][0]]
    B = MODELS["closed"][1]
    x = np.zeros(3)
    Y = np.empty((N, 3))
    for k in range(N):
        Y[k] = x
        Ad = expm(A[int(k >= N // 2)] * dt)
        Bd = np.linalg.solve(A[int(k >= N // 2)], (Ad - np.eye(3)) @ B)
        x = Ad @ x + Bd[:, 0] * 48.0
    return np.arange(N) * dt, Y


def test_true_model_gives_near_zero_active_residuals():
    t, Y = _record()
    bank = ObserverBank(MODELS, POLES)
    R = bank.residuals(t, [48.0], Y)
    # closed observers on the closed half: only the triangle-hold error of a
    # piecewise-exponential output remains (the start-up current rises at 870 A/s)
    assert np.abs(R[:1500, 0, :]).max() < 5e-3
    assert np.abs(R[100:1500, 0, :]).max() < 5e-4   # 0.5 % of the omega threshold
    assert np.abs(R[1000:1500, 0, :]).max() < 1e-5
    # the wrong model drifts: the open observer of omega leaves its threshold band
    assert np.abs(R[1000:1500, 1, 1]).max() > 0.05


def test_zero_order_hold_is_much_worse_at_start_up():
    t, Y = _record(600)
    foh = ObserverBank(MODELS, POLES).residuals(t, [48.0], Y)
    zoh = ObserverBank(MODELS, POLES, hold="zoh").residuals(t, [48.0], Y)
    assert np.abs(zoh[:, 0, 0]).max() > 0.2 > 0.03 > 10 * np.abs(foh[:, 0, 0]).max()


def test_data_checks():
    bank = ObserverBank(MODELS, POLES)
    t = np.arange(100) * 1e-3
    y = np.zeros((100, 3))
    with pytest.raises(BankError, match="uniformly spaced"):
        bank.run(np.r_[t[:50], t[50:] + 1e-4], [48.0], y, TABLE4)
    with pytest.raises(BankError, match=r"y must have shape \(100, 3\)"):
        bank.run(t, [48.0], y[:, :2], TABLE4)
    with pytest.raises(BankError, match="u must have shape"):
        bank.run(t, np.zeros((100, 2)), y, TABLE4)
    with pytest.raises(BankError, match="inf"):
        bank.run(t, [48.0], np.full((100, 3), np.inf), TABLE4)
    with pytest.raises(BankError, match="no thresholds"):
        bank.run(t, [48.0], y)
    with pytest.raises(BankError, match="method must be"):
        bank.run(t, [48.0], y, TABLE4, method="magic")
    with pytest.raises(BankError, match="at least 2 samples"):
        bank.run(t[:1], [48.0], y[:1], TABLE4)


def test_schur_path_is_accurate_on_a_strongly_non_normal_observer():
    # huge gain on a weakly observable direction: ill-conditioned eigenvectors
    rng = np.random.default_rng(0)
    n = 6
    A = (-np.diag(np.arange(1.0, n + 1)) + 0.5 * np.diag(np.ones(n - 1), 1)
         + 0.3 * rng.normal(size=(n, n)))
    c = rng.normal(size=n)
    from diagnosis import observer_gain
    L = observer_gain(A, c, [complex(-8 - 4 * k, s) for k in range(3) for s in (1, -1)])
    F = A - np.outer(L, c)
    G = np.column_stack([rng.normal(size=n), L])
    P, a, b = discretize(F, G, 1e-3, "foh")
    bb = BlockBank([P], [a], [b], [-c], [[0.0, 1.0]])
    w = np.column_stack([rng.normal(size=3000), np.cumsum(rng.normal(size=3000)) * 1e-2])
    x0 = np.zeros((1, n))
    r1, _ = bb.run(x0, w)
    bb2 = BlockBank([P], [a], [b], [-c], [[0.0, 1.0]])
    bb2._lifted, bb2._modal = [0], []
    r2, _ = bb2.run(x0, w)
    r3, _ = bb.run_direct(x0, w)
    scale = np.abs(r3).max()
    np.testing.assert_allclose(r2, r3, atol=1e-8 * scale)
    np.testing.assert_allclose(r1, r3, atol=1e-6 * scale)


def test_first_order_filter_equals_lfilter_without_the_private_fast_path(monkeypatch):
    """lti's direct call of lfilter's C routine and its public fallback agree."""
    import numpy as np
    from scipy.signal import lfilter

    from diagnosis import lti

    rng = np.random.default_rng(7)
    g = rng.normal(size=500) + 1j * rng.normal(size=500)
    lm, z0 = 0.93 * np.exp(0.2j), 0.4 - 0.1j
    ref = lfilter([1.0], [1.0, -lm], g, zi=[lm * z0])[0]
    np.testing.assert_allclose(lti._first_order(lm, g, z0), ref, rtol=1e-12, atol=1e-12)
    monkeypatch.setattr(lti, "_linear_filter", None)      # as if scipy moved its private routine
    np.testing.assert_allclose(lti._first_order(lm, g, z0), ref, rtol=1e-12, atol=1e-12)
