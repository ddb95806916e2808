"""Observer schemes (DOS, GOS, auto), reduced observers, feed-through, gain algorithms,
full-output observers: on the paper's plant and on small switched plants built here."""
import numpy as np
import pytest

import control
from diagnosis import ObserverBank

from _diag_plants import PLANTS, simulate, smooth_input
from _diag_paper import MODELS as PAPER

SCHEMES = ("dos", "gos", "auto")
N = 300


def _bank(plant, scheme, **kw):
    models, dt = PLANTS[plant]
    return ObserverBank(models, scheme=scheme, dt=dt, **kw), models, dt


def _mode_run(models, dt, mode, seed=1, bias=None, n=N):
    A, B, C, D = models[mode]
    rng = np.random.default_rng(seed)
    t, u = smooth_input(n, B.shape[1], dt, seed=seed)
    x0 = rng.normal(size=A.shape[0])
    y, _ = simulate(models, [mode] * n, t, u, x0)
    if bias is not None:
        y = y + bias
    return t, u, y, x0


def _union_x0(bank, models, mode, x0):
    # every plant here names its states x1..xn in every mode (same order)
    xu = np.zeros(bank.n_states)
    xu[:x0.size] = x0
    return xu


@pytest.mark.parametrize("scheme", SCHEMES)
@pytest.mark.parametrize("plant", sorted(PLANTS))
def test_fault_free_noiseless_residuals_vanish(plant, scheme):
    bank, models, dt = _bank(plant, scheme)
    for i, mode in enumerate(bank.mode_names):
        t, u, y, x0 = _mode_run(models, dt, mode, seed=i)
        r = bank.residuals(t, u, y, x0=_union_x0(bank, models, mode, x0))[:, i]
        mon = bank.monitored[i]
        assert mon.all() and np.all(np.isfinite(r))
        scale = np.abs(y).max()
        # exact but for the triangle hold on y (y is not linear between samples)
        assert np.abs(r[:, mon]).max() < 1e-4 * scale, (plant, scheme, mode)


@pytest.mark.parametrize("scheme", ("dos", "gos"))
def test_ignoring_feedthrough_fails_the_residual_test(scheme):
    # the starter plant has D != 0 on two outputs: a bank built as if D = 0
    # leaves residuals of the size of the inputs on the observers reading them
    models, dt = PLANTS["starter"]
    no_d = {k: (A, B, C, np.zeros_like(D)) for k, (A, B, C, D) in models.items()}
    good = ObserverBank(models, scheme=scheme, dt=dt)
    bad = ObserverBank(no_d, scheme=scheme, dt=dt)
    t, u, y, x0 = _mode_run(models, dt, "start")
    rg = good.residuals(t, u, y, x0=x0)[:, 0]
    rb = bad.residuals(t, u, y, x0=x0)[:, 0]
    scale = np.abs(y).max()
    assert np.abs(rg).max() < 1e-4 * scale
    reads_d = good.reads[0][:, [2, 3]].any(axis=1)          # residuals reading y3 or y4
    assert reads_d.all() if scheme == "gos" else reads_d.tolist() == [False, False, True, True]
    assert np.abs(rb[:, reads_d]).max(axis=0).min() > 1e-2 * scale


@pytest.mark.parametrize("scheme", SCHEMES)
@pytest.mark.parametrize("plant", sorted(PLANTS))
def test_a_sensor_bias_moves_exactly_the_residuals_that_read_it(plant, scheme):
    bank, models, dt = _bank(plant, scheme)
    m, M = bank.n_outputs, bank.n_modes
    t = np.arange(N) * dt
    for f in range(m):
        # the bank is linear: the effect of a bias is its response alone
        y = np.zeros((N, m))
        y[N // 3:, f] = 1.0
        r = bank.residuals(t, np.zeros(bank.n_inputs), y)
        moved = np.nan_to_num(np.abs(r)).max(axis=0) > 1e-9        # (M, m)
        np.testing.assert_array_equal(moved, bank.reads[:, :, f] & bank.monitored,
                                      err_msg=f"{plant}/{scheme}: bias on y{f + 1}")
    for i in range(M):
        sch = bank.scheme_of[i]
        assert sch in ("dos", "gos") and (scheme == "auto" or sch == scheme)
        for j in range(m):
            if not bank.monitored[i, j]:
                continue
            want = {j} if sch == "dos" else {k for k in range(m) if k != j}
            assert set(np.flatnonzero(bank.reads[i, j]).tolist()) == want


def test_reduced_orders_and_unreached_outputs():
    bank, _, _ = _bank("tanks", "dos")
    # closed valve: each level sees only its own tank, the valve flow nothing
    # (its residual is the measurement: the model says 0)
    assert bank.order.tolist() == [[2, 2, 2], [1, 1, 0]]
    assert bank.monitored.all()
    assert bank.reached.tolist() == [[True, True, True], [True, True, False]]
    gos, _, _ = _bank("tanks", "gos")
    # GOS in the closed mode: y1's observer reads y2, y3 (tank 2 only), y2's
    # reads y1, y3 (tank 1 only), y3's reads both levels
    assert gos.order[1].tolist() == [1, 1, 2]


def test_auto_records_what_isolates_single_sensor_faults():
    # paper, starter: DOS isolates structurally, but each single-output
    # observer absorbs a sustained bias of its own sensor (dc gain
    # prod(eig A) / prod(poles), ~1e-4 with poles twice the fastest mode):
    # auto takes GOS, whose residuals keep the bias, and says why
    for plant in ("paper", "starter"):
        auto, _, _ = _bank(plant, "auto")
        dos, _, _ = _bank(plant, "dos")
        assert set(auto.scheme_of) == {"gos"} and all(auto.isolating)
        assert np.all(np.abs(np.diagonal(dos.dc_sensitivity, axis1=1, axis2=2)).min(axis=1) < 1e-3)
        assert np.all(auto.visibility.min(axis=1) > 10 * dos.visibility.min(axis=1))
        assert all(r.startswith("gos (dos: isolates") for r in auto.scheme_reason)
    # three sensors of one integrated position: a sustained bias on one of them
    # is absorbed by its own observer's integrator (DOS), the other two see it
    red, _, _ = _bank("redundant", "auto")
    assert red.scheme_of == ["gos"] and red.isolating == [True]
    dos, _, _ = _bank("redundant", "dos")
    assert dos.isolating == [False]
    np.testing.assert_allclose(dos.dc_sensitivity[0], 0.0, atol=1e-9)
    sig = np.abs(red.dc_sensitivity[0]) > 1e-6
    assert sig.tolist() == [[False, True, True], [True, False, True], [True, True, False]]
    # tanks, closed valve: tank 1 is a lone integrator, nothing isolates a
    # sustained bias on h1 there; auto keeps the paper's scheme and says so
    # (open valve: GOS, 9x more visible than DOS)
    tanks, _, _ = _bank("tanks", "auto")
    assert tanks.scheme_of == ["gos", "dos"] and tanks.isolating == [True, False]
    assert tanks.scheme_reason[1].startswith("dos (dos: does not isolate")


def test_gain_algorithm_is_recorded():
    distinct = ObserverBank(PAPER, [-70 + 1j, -70 - 1j, -70])
    assert (distinct.algorithm == "place").all()
    repeated = ObserverBank(PAPER, [-70, -70, -70])
    assert (repeated.algorithm == "acker").all()
    assert repeated.tracker_algorithm == ["place", "place"]
    sig = [3e-3, 0.01, 3e-3]
    kal = ObserverBank(PAPER, [-70 + 1j, -70 - 1j, -70], noise=sig, process_noise=[1.0, 5.0, 0.01])
    assert kal.tracker_algorithm == ["kalman", "kalman"]
    assert (kal.algorithm == "place").all()            # the residual observers keep their poles
    A, B, C, D = PAPER["closed"]
    L, _, _ = control.lqe(A, np.eye(3), C, np.diag([1.0, 25.0, 1e-4]), np.diag(np.square(sig)))
    np.testing.assert_allclose(kal.tracker("closed").L, L, rtol=1e-8)
    with pytest.raises(Exception, match="needs noise"):
        ObserverBank(PAPER, process_noise=1.0)


@pytest.mark.parametrize("plant", ["starter", "tanks"])
def test_full_output_observer_tracks_the_state(plant):
    models, dt = PLANTS[plant]
    bank = ObserverBank(models, dt=dt)
    mode = bank.mode_names[0]
    n = int(20 * bank.time_constant / dt) + 50          # 20 observer time constants
    t, u, y, x0 = _mode_run(models, dt, mode, n=n)
    states, innov = bank.track(t, u, y, x0=np.zeros(bank.n_states))
    _, X = simulate(models, [mode] * n, t, u, x0)
    tail = slice(n - 20, n)
    err = np.abs(states[tail, 0] - X[tail]).max()
    assert err < 1e-3 * np.abs(X).max()
    assert np.abs(innov[tail, 0]).max() < 1e-3 * np.abs(y).max()


def _switched(models, dt, tau, n_per, n_cycles, seed=3):
    names = list(models)
    N = n_per * n_cycles
    modes = [names[(k // n_per) % len(names)] for k in range(N)]
    p = next(iter(models.values()))[1].shape[1]
    t, u = smooth_input(N, p, dt, seed=seed)
    u = np.abs(u) + 0.5
    n = max(A.shape[0] for A, *_ in models.values())
    y, _ = simulate_union(models, modes, t, u, np.zeros(n))
    return t, u, y, modes


def simulate_union(models, modes, t, u, x0):
    # a mode may have fewer states (the first n_i of the union): the others
    # are 0 there (e.g. a tank drained while disconnected)
    n = x0.size
    full = {}
    for k_, (A, B, C, D) in models.items():
        ni = A.shape[0]
        Af = np.zeros((n, n))
        Af[:ni, :ni] = A
        Af[ni:, ni:] = -1e9 * np.eye(n - ni)         # at 0 within a sample
        Bf = np.zeros((n, B.shape[1]))
        Bf[:ni] = B
        Cf = np.zeros((C.shape[0], n))
        Cf[:, :ni] = C
        full[k_] = (Af, Bf, Cf, D)
    return simulate(full, modes, t, u, x0)


def _learnt(bank, t, u, y, modes, opts, tau, dt):
    from diagnosis import thresholds_from_data
    names = bank.mode_names
    true = np.array([names.index(m) for m in modes])
    quiet = np.ones(t.size, bool)
    for s in np.r_[0, np.flatnonzero(np.diff(true)) + 1]:
        quiet[s:s + int(5 * tau / dt)] = False
    R = bank.run(t, u, y, thresholds=np.ones((bank.n_modes, bank.n_outputs)), mode0=modes[0],
                 options=opts).residuals
    T = np.ones((bank.n_modes, bank.n_outputs))
    for i in range(bank.n_modes):
        T[i] = thresholds_from_data(R[:, [i], :], mask=quiet & (true == i))[0]
    return np.maximum(np.nan_to_num(T, nan=1.0), 0.01 * np.ptp(y, axis=0))


@pytest.mark.parametrize("plant", ["starter", "states"])
def test_switched_run_with_reduced_observers_and_handover(plant):
    from diagnosis import Options
    if plant == "starter":
        models, dt = PLANTS["starter"]
    else:
        # the paper's motor-pump-tank and a mode without the tank state
        # (3 states vs 2: a storage element in derivative causality there)
        A, B, C, D = PAPER["closed"]
        models = {"tank": (A, B, C, D), "no_tank": (A[:2, :2], B[:2], C[:, :2], D)}
        dt = 1e-3
    bank = ObserverBank(models, dt=dt)
    tau = bank.time_constant
    opts = Options(lookback=5 * tau, periodic=5 * tau, missed_after=10 * tau)
    n_per = int(40 * tau / dt)
    t, u, y, modes = _switched(models, dt, tau, n_per, 4)
    T = _learnt(bank, t, u, y, modes, opts, tau, dt)
    res = bank.run(t, u, y, thresholds=T, mode0=modes[0], options=opts)
    assert res.mode_accuracy(modes) >= 0.99
    assert not res.alarms.any()
    assert len(res.switches) == 3
    # a bias of 5 % of the range on each sensor is isolated to it within 10 time constants
    for f in range(bank.n_outputs):
        k0 = 2 * n_per + n_per // 3
        yb = y.copy()
        yb[k0:, f] += 0.05 * np.ptp(y[:, f])
        rb = bank.run(t, u, yb, thresholds=T, mode0=modes[0], options=opts)
        assert rb.isolated and rb.isolated[0][1] == bank.output_names[f], (f, rb.isolated)
        assert rb.isolated[0][0] - t[k0] <= 10 * tau


@pytest.mark.parametrize("plant", ["paper", "starter", "redundant"])
def test_sensors_matching_reads_each_scheme(plant):
    # DOS: slot f fired alone -> sensor f; GOS: every slot but f -> sensor f
    for scheme in ("dos", "gos"):
        bank, _, _ = _bank(plant, scheme)
        m = bank.n_outputs
        for i in range(bank.n_modes):
            for f in range(m):
                fired = bank.reads[i, :, f] & bank.monitored[i]
                if not fired.any():
                    continue
                assert f in bank.sensors_matching(fired, i)
                want = np.arange(m) == f if scheme == "dos" else np.arange(m) != f
                np.testing.assert_array_equal(fired, want & bank.monitored[i])
        assert bank.sensors_matching(np.zeros(m, bool), 0) == []
